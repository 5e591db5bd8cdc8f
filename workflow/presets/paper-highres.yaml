# BF05's high-resolution study (their Figs. 3, 5, 6): ~160 000 SPH particles, R_in = 0.5 au, 8 orbits of gas
# relaxation then 8 orbits with dust, the intermediate grain sizes 100 um to 10 cm where drag matters most.
#   snakemake --configfile workflow/presets/paper-highres.yaml --workflow-profile workflow/profiles/slurm
# Overlays config.yaml. Runtimes are first-attempt limits [min]; a timed-out job is retried and resumes from
# its last snapshot (SLURM profile: retries, rerun-incomplete).

results: results/paper-highres

disc:
  H_over_R: 0.1         # at 100 au (BF05 give no temperature; PHYSICS.md section 1)
  N_gas: 160000
  R_in_au: 0.5
  r_acc_au: 0.4

relax:
  duration: 8orbits
  dt_out: 0.25orbits
  checkpoint_every: 30min   # a restart file every 30 min of wall-clock time between snapshots
  resources: {threads: 32, mem_mb: 32000, runtime: 10080}

dust:
  sizes: [100um, 1mm, 1cm, 10cm]
  duration: 8orbits
  dt_out: 100yr
  checkpoint_every: 30min   # a run killed without warning loses at most ~30 min (and a step)
  resources: {threads: 32, mem_mb: 32000, runtime: 10080}

reduce:
  nR: 96
  nz: 64
  nxy: 256
  resources: {threads: 8, mem_mb: 32000, runtime: 360}
