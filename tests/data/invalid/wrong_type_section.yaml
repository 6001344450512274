# a section must be a mapping
name: wrong-type-section
outer: 20
