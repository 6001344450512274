# kind waypoints needs the waypoints block
name: missing-waypoints
reference: {kind: waypoints}
