# dustsph study configuration as resolved by the workflow (defaults filled in)
# created_utc: 2026-12-22T12:19:02+00:00
# dustsph_version: 0.1.0
# git_commit: abcdee2
# host: vm
# python_version: 3.11.7
# rule: write_config
# snakemake_version: 9.27.2
disc: {H_code: H, H_over_R: 0.1, M_gas: 0.0099, M_star: 1.0, N_gas: 80000, R0_au: 100.0,
  R_in_au: 5.0, R_out_au: 300.0, av_beta: 0.0, av_noise: 5.0, av_switch: balsara,
  p: 1.5, placement: quasi-random, pressure_corrected: false, q: 0.375, r_acc_au: 4.0,
  r_escape_au: 3000.0, seed: 42, zeta: 0.1}
dust:
  backreaction: false
  checkpoint_every: 30min
  drag: implicit
  dt_out: 100yr
  duration: 2000yr
  dust_fraction: 0.01
  grain_density_gcc: 1.0
  resources: {mem_mb: 4000, runtime: 600, threads: 1}
  sizes: [100um, 1mm]
initial_gas: {file: '', infile: ''}
physics: {}
reduce:
  extent_au: null
  nR: 64
  nxy: 128
  nz: 48
  nz_edge: 64
  nz_vprof: 101
  profile_radius_au: 150.0
  r_max_au: null
  r_min_au: null
  r_spacing: log
  resources: {mem_mb: 4000, runtime: 60, threads: 1}
  z_edge_max_au: null
  z_max_au: null
  z_spacing: sinh
relax:
  checkpoint_every: 30min
  dt_out: 0.5orbits
  duration: 8orbits
  resources: {mem_mb: 4000, runtime: 600, threads: 2}
results: results/fig56-80k
