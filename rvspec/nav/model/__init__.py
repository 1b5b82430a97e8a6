"""The world the layers act in: the scenario schema and its checks (`scenario`, `safe_yaml`),
plane geometry on arrays (`geometry`), the map with its regions, doors and distance fields
(`world`), and the one discrete unicycle model of prediction and execution (`dynamics`)."""
