# the control horizon cannot exceed the prediction horizon
name: nc-above-np
outer: {Np: 20, Nc: 30}
