# the control horizon cannot exceed the prediction horizon
name: inner-nc-above-np
inner: {Np: 10, Nc: 12}
