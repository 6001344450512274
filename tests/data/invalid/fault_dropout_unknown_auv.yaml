# a dropout of an AUV that does not exist
name: fault-dropout-unknown-auv
faults:
  sensing:
    dropout: {start: 40.0, end: 50.0, auv: 9}
