# BF05's low-resolution study (their Figs. 1, 2, 4): ~25 000 SPH particles, R_in = 0.5 au, 8 orbits of gas
# relaxation then 8 orbits with dust, all eight grain sizes. A cluster job per size:
#   snakemake --configfile workflow/presets/paper-lowres.yaml --workflow-profile workflow/profiles/slurm
# Overlays config.yaml (keys not given here keep the defaults there). With block time steps (the default)
# the relaxation took 10 min on one thread of a 2-core laptop and one orbit with dust ~2.5 min on 2 threads
# (benchmarks/README.md); with BF05's global step (`physics: {time_stepping: global}`) a run takes ~10^6
# steps. The runtimes below are first-attempt limits for either; the SLURM profile retries a timed-out job,
# which resumes from its last snapshot with twice (then three times) the limit.

results: results/paper-lowres

disc:
  H_over_R: 0.1         # at 100 au (BF05 give no temperature; PHYSICS.md section 1)
  N_gas: 25000
  R_in_au: 0.5
  r_acc_au: 0.4

relax:
  duration: 8orbits
  dt_out: 0.25orbits
  checkpoint_every: 30min   # a restart file every 30 min of wall-clock time between snapshots
  resources: {threads: 16, mem_mb: 8000, runtime: 2880}

dust:
  sizes: [1um, 10um, 100um, 1mm, 1cm, 10cm, 1m, 10m]
  duration: 8orbits
  dt_out: 100yr
  checkpoint_every: 30min   # a run killed without warning loses at most ~30 min (and a step)
  resources: {threads: 16, mem_mb: 8000, runtime: 2880}

reduce:
  nR: 64
  nz: 48
  nxy: 128
  resources: {threads: 4, mem_mb: 8000, runtime: 120}
