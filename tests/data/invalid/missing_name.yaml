# every scenario has a name
seed: 3
