# the streaming threshold must be positive
name: output-stream-zero
output: {stream_above_mb: 0.0}
