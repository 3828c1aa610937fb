"""``ca3p-graph``: what a running node set offers, as a ROS 2 user would list it with ``ros2 node/topic/service/action
list`` and ``tf2_tools view_frames``, in one text (or ``--json``).

It joins the graph as one node (``ca3p_graph``, hidden from the listing), listens ``--wait`` wall seconds for
discovery and for ``/tf`` and ``/tf_static`` (up to ``--wait`` more while an endpoint's node is not yet known by
name: on a loaded machine a participant's node names come seconds after its endpoints), and prints:

- the nodes;
- every topic with its type, the RIHS01 type hash its publishers (else subscribers) announce, and which nodes
  publish and subscribe;
- every TF frame with its parent, static or not, and how often it came (Hz, wall time);
- every action with its type, the installed type's hash and its server nodes;
- every service with its type, the installed type's hash and its server nodes. The parameter and type-description
  services that rclpy gives each node, and the topics and services under an action's ``_action/``, are counted
  but not listed unless ``--all``.

Exit codes: 0 listed; 1 no other node found in ``--wait``; 2 a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field

from ca3p_msgs_py import names

from .replay import _strip_ros_args
from .schemas import type_hash

NODE_NAME = "ca3p_graph"
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  #: what the graph API gives for an endpoint whose node is not yet discovered
#: the services rclpy creates for every node (parameters, type descriptions): listed only with --all
PER_NODE_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "get_type_description",
                     "list_parameters", "set_parameters", "set_parameters_atomically")


@dataclass
class Endpoint:
    """A topic, service or action: its types, type hashes and the nodes on each side."""

    name: str
    types: list[str]
    hashes: list[str] = field(default_factory=list)
    servers: list[str] = field(default_factory=list)  # publishers of a topic
    clients: list[str] = field(default_factory=list)  # subscribers of a topic


@dataclass
class Frame:
    """One TF frame: its parent, whether it came on ``/tf_static``, and its messages per wall second (first to
    last received; 0 for a static frame or one seen once)."""

    child: str
    parent: str
    static: bool
    rate_hz: float


@dataclass
class Graph:
    """What :func:`collect` saw; ``hidden`` counts what ``--all`` would add."""

    nodes: list[str]
    topics: list[Endpoint]
    frames: list[Frame]
    actions: list[Endpoint]
    services: list[Endpoint]
    hidden: dict[str, int]
    wait_s: float


def _hidden(name: str) -> bool:
    """An action's internals or a per-node rclpy service."""
    return "/_action/" in name or name.rsplit("/", 1)[-1] in PER_NODE_SERVICES


def _full(name: str, namespace: str) -> str:
    return (namespace.rstrip("/") + "/" + name) if namespace else "/" + name


def _names_pending(node) -> bool:
    """Whether some topic endpoint's node is not yet known by name."""
    for name, _types in node.get_topic_names_and_types():
        for info in (*node.get_publishers_info_by_topic(name), *node.get_subscriptions_info_by_topic(name)):
            if info.node_name == UNKNOWN_NODE:
                return True
    return False


def collect(wait_s: float, show_all: bool = False, argv: list[str] | None = None) -> Graph:
    """Join the graph for ``wait_s`` wall seconds and read it (``argv``: the command line's ``--ros-args``)."""
    import rclpy
    from ca3p_msgs_py.ros.qos import TF_QOS, TF_STATIC_QOS
    from rclpy.action import get_action_names_and_types, get_action_server_names_and_types_by_node
    from rclpy.executors import SingleThreadedExecutor
    from tf2_msgs.msg import TFMessage

    seen: dict[str, list] = {}  # child -> [parent, static, count, first and last receipt (monotonic s)]

    def on_tf(static: bool):
        def take(msg) -> None:
            now = time.monotonic()
            for t in msg.transforms:
                entry = seen.setdefault(t.child_frame_id, [t.header.frame_id, static, 0, now, now])
                entry[0], entry[1], entry[2], entry[4] = t.header.frame_id, static, entry[2] + 1, now
        return take

    context = rclpy.Context()
    rclpy.init(args=argv, context=context)
    try:
        node = rclpy.create_node(NODE_NAME, context=context)
        node.create_subscription(TFMessage, names.TF, on_tf(False), TF_QOS)
        node.create_subscription(TFMessage, names.TF_STATIC, on_tf(True), TF_STATIC_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + wait_s
        while time.monotonic() < end or (time.monotonic() < end + wait_s and _names_pending(node)):
            executor.spin_once(timeout_sec=0.05)
        own = _full(node.get_name(), node.get_namespace())
        nodes = sorted({_full(n, ns) for n, ns in node.get_node_names_and_namespaces()} - {own})
        hidden = {"topics": 0, "services": 0}

        topics = []
        for name, types in sorted(node.get_topic_names_and_types()):
            if _hidden(name) and not show_all:
                hidden["topics"] += 1
                continue
            pubs = [i for i in node.get_publishers_info_by_topic(name) if _full(i.node_name, i.node_namespace) != own]
            subs = [i for i in node.get_subscriptions_info_by_topic(name)
                    if _full(i.node_name, i.node_namespace) != own]
            if not pubs and not subs:
                continue  # only this tool's own /tf subscriptions
            topics.append(Endpoint(name, list(types), sorted({str(i.topic_type_hash) for i in (pubs or subs)}),
                                   sorted({_full(i.node_name, i.node_namespace) for i in pubs}),
                                   sorted({_full(i.node_name, i.node_namespace) for i in subs})))

        servers: dict[str, set[str]] = {}
        action_servers: dict[str, set[str]] = {}
        for full in nodes:
            ns, _, short = full.rpartition("/")
            for name, _types in node.get_service_names_and_types_by_node(short, ns or "/"):
                servers.setdefault(name, set()).add(full)
            for name, _types in get_action_server_names_and_types_by_node(node, short, ns or "/"):
                action_servers.setdefault(name, set()).add(full)
        services = []
        for name, types in sorted(node.get_service_names_and_types()):
            if not servers.get(name):
                continue  # this tool's own per-node services, or a client only
            if _hidden(name) and not show_all:
                hidden["services"] += 1
                continue
            services.append(Endpoint(name, list(types), [h for h in map(type_hash, types) if h],
                                     sorted(servers[name])))
        actions = [Endpoint(name, list(types), [h for h in map(type_hash, types) if h],
                            sorted(action_servers.get(name, ())))
                   for name, types in sorted(get_action_names_and_types(node))]
        node.destroy_node()
        executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)
    frames = [Frame(child, parent, static, 0.0 if static or last <= first else round((count - 1) / (last - first), 1))
              for child, (parent, static, count, first, last) in sorted(seen.items())]
    return Graph(nodes, topics, frames, actions, services, hidden, wait_s)


def format_text(graph: Graph) -> str:
    """The listing as text, one section per kind."""
    lines = [f"ca3p-graph: {len(graph.nodes)} nodes after {graph.wait_s:g} s (wall)", "", "Nodes"]
    lines += [f"  {n}" for n in graph.nodes]
    lines += ["", f"Topics ({len(graph.topics)}; type, type hash, publishers -> subscribers)"]
    for t in graph.topics:
        lines.append(f"  {t.name}  {', '.join(t.types)}  {', '.join(t.hashes) or '-'}")
        lines.append(f"      {', '.join(t.servers) or '-'} -> {', '.join(t.clients) or '-'}")
    lines += ["", f"TF frames ({len(graph.frames)}; parent -> child)"]
    for f in graph.frames:
        lines.append(f"  {f.parent} -> {f.child}  " + ("static" if f.static else f"{f.rate_hz:g} Hz"))
    for title, items in (("Actions", graph.actions), ("Services", graph.services)):
        lines += ["", f"{title} ({len(items)}; type, type hash, servers)"]
        for e in items:
            lines.append(f"  {e.name}  {', '.join(e.types)}  {', '.join(e.hashes) or '-'}  {', '.join(e.servers)}")
    if any(graph.hidden.values()):
        lines += ["", f"not listed (--all): {graph.hidden['topics']} action-internal topics, "
                      f"{graph.hidden['services']} per-node parameter/type-description and action-internal services"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    full = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(prog="ca3p-graph", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--wait", type=float, default=3.0, help="wall s of discovery and TF listening (> 0)")
    parser.add_argument("--all", action="store_true", help="also the per-node and action-internal services/topics")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = parser.parse_args(_strip_ros_args(full[1:]))
    if not args.wait > 0.0:
        parser.error(f"--wait must be > 0 s, got {args.wait}")
    graph = collect(args.wait, args.all, full)
    print(json.dumps(asdict(graph), indent=2) if args.json else format_text(graph))
    if not graph.nodes:
        print(f"ca3p-graph: no other node found in {args.wait:g} s (ROS_DOMAIN_ID, discovery range?)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
