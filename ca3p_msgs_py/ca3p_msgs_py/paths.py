"""Where this package's data files are (``data/``: scenes, tabletop.yaml, the Fast DDS profile).

Found from this file rather than through ``importlib.resources``: from the repository root the
package folder ``ca3p_msgs_py/`` shadows the package as a namespace package, and
``resources.files`` then points at the wrong folder.
"""

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"
