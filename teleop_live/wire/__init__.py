"""What crosses Zenoh: the schema and its keys, the commands, the state and info messages, a
split node's own-side state, and the split channel's binary frames."""
