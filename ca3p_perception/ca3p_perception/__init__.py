"""ArUco perception of the planar pose of every body on the table."""
