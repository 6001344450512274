# more than one plan exchange per controller period is not implemented (docs/decisions.md "Communication")
name: exchanges-per-step-two
topology: {exchanges_per_step: 2}
