# duration > 0
name: negative-duration
duration: -5.0
