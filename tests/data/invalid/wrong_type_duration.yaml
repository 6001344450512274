# duration must be a number of seconds
name: wrong-type-duration
duration: long
