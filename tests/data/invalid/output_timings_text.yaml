# a flag given as text
name: output-timings-text
output: {timings: "no"}
