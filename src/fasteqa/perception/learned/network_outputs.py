"""Names of the network's outputs, in order (shared by the torch network and the ONNX runner)."""

OUTPUTS = ("category", "room", "color", "state", "surface", "dominant_room", "presence")
