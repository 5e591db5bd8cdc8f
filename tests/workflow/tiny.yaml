# A tiny study for the tests: a few hundred particles, two grain sizes, short times (overlays config.yaml).
disc:
  N_gas: 300
  R_in_au: 20.0
  r_acc_au: 15.0
  H_over_R: 0.05         # the thin disc: half the steps of the default 0.1 (test time)
relax:
  duration: 200yr
  dt_out: 100yr
  resources: {threads: 1, mem_mb: 1000, runtime: 10}
dust:
  sizes: [100um, 1mm]
  duration: 500yr
  dt_out: 100yr
  resources: {threads: 1, mem_mb: 1000, runtime: 10}
reduce:
  nR: 16
  nz: 12
  nxy: 32
  resources: {threads: 1, mem_mb: 1000, runtime: 10}
