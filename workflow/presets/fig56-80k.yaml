# BF05's Figs. 5 and 6 (the settling of 100 um and 1 mm grains) from 80 000 gas particles, sized for a 2-core
# machine: BF05 used ~160 000 particles and R_in = 0.5 au; here R_in = 5 au (the innermost orbits set the cost),
# 8 orbits of gas relaxation, then 2000 yr with dust (Fig. 6 reads 400 yr after injection, Fig. 5 every output).
# 1 h 9 min on 2 cores (2026-12-22, abcdee2; results/reference/fig56-80k/, docs/bf05-comparison.md).
#   snakemake --cores 2 --configfile workflow/presets/fig56-80k.yaml
#   snakemake --cores 2 reference --configfile workflow/presets/fig56-80k.yaml   (results/reference/fig56-80k)
# Overlays config.yaml; resumable (`--rerun-incomplete` picks up a killed run at its last snapshot).

results: results/fig56-80k

disc:
  H_over_R: 0.1         # at 100 au (BF05 give no temperature; PHYSICS.md section 1)
  N_gas: 80000
  R_in_au: 5.0
  r_acc_au: 4.0

relax:
  duration: 8orbits
  dt_out: 0.5orbits
  checkpoint_every: 30min
  resources: {threads: 2, mem_mb: 4000, runtime: 600}

dust:
  sizes: [100um, 1mm]
  duration: 2000yr
  dt_out: 100yr
  checkpoint_every: 30min
  resources: {threads: 1, mem_mb: 4000, runtime: 600}

reduce:
  nR: 64
  nz: 48
  nxy: 128
  resources: {threads: 1, mem_mb: 4000, runtime: 60}
