# base is a builtin name, a scenario file or an inline mapping
name: base-not-scenario
base: 5
