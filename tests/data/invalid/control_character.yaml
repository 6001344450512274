name: control-character
seed: 3
