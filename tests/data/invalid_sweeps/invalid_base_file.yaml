# a base file is relative to this sweep file, and validated
name: invalid-base-file
base: ../invalid/nc_above_np.yaml
