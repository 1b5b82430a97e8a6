"""The route layer: routes over the graph that the route monitors accept (`routes`), and the
traffic rules shared by the robots of a run (`traffic`)."""
