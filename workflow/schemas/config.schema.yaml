$schema: "https://json-schema.org/draft/2020-12/schema"
title: dustsph study configuration
description: >
  One grain-size study after Barriere-Fouchet et al. (2005): set up a gas disc, relax it once, then one
  two-fluid run per grain size, reduce every run to netCDF and draw the figures. Every parameter has a type,
  a unit (in brackets) and a default; unknown keys are errors. Times are code units (a plain number; one
  code unit ~ 159.2 yr) or a number with a unit, 'yr' or 'orbits' (orbits at 100 au, ~1000 yr).
type: object
additionalProperties: false

$defs:
  time:
    description: "a time [code units, or a number with unit 'yr' or 'orbits' (orbits at R = 100 au)]"
    oneOf:
      - type: number
        exclusiveMinimum: 0
      - type: string
        pattern: "^([0-9]+\\.?[0-9]*|\\.[0-9]+)([eE][-+]?[0-9]+)?(yr|orbits?)?$"
  resources:
    type: object
    additionalProperties: false
    properties:
      threads:
        description: "CPU threads of the job; NUMBA_NUM_THREADS follows it (capped by --cores) [-]"
        type: integer
        minimum: 1
        maximum: 1024
        default: 1
      mem_mb:
        description: "memory requested for the job [MB]"
        type: integer
        minimum: 100
        default: 2000
      runtime:
        description: "wall-clock limit requested for the first attempt; attempt n asks for n times this [min]"
        type: integer
        minimum: 1
        default: 60

properties:
  results:
    description: "root folder of all outputs, relative to the working directory [path]"
    type: string
    pattern: "^[A-Za-z0-9_./-]+$"
    default: results

  disc:
    description: "the gas disc (dustsph setup disc; BF05 section 4, PHYSICS.md section 1)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      N_gas:
        description: "number of gas particles [-] (BF05: ~25 000 low, ~160 000 high resolution)"
        type: integer
        minimum: 10
        maximum: 100000000
        default: 2000
      M_gas:
        description: "gas disc mass [M_sun] (BF05: 0.0099)"
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.0099
      R_in_au:
        description: "inner radius of the disc [au] (BF05: 0.5); must be smaller than R_out_au"
        type: number
        exclusiveMinimum: 0
        default: 10.0
      R_out_au:
        description: "outer radius of the disc [au] (BF05: 300)"
        type: number
        exclusiveMinimum: 0
        maximum: 100000
        default: 300.0
      p:
        description: "surface density index, Sigma ~ R^-p [-] (BF05: 3/2)"
        type: number
        minimum: 0
        exclusiveMaximum: 2
        default: 1.5
      q:
        description: "sound speed index, c_s ~ R^-q, T ~ R^-2q [-] (BF05: 3/8)"
        type: number
        minimum: 0
        maximum: 2
        default: 0.375
      H_over_R:
        description: "aspect ratio H/R at R0_au [-] (not given in our copy of BF05; PHYSICS.md: 0.05)"
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.05
      R0_au:
        description: "reference radius of the power laws [au] (BF05: 100)"
        type: number
        exclusiveMinimum: 0
        default: 100.0
      r_acc_au:
        description: "accretion radius of the star [au] (BF05: 0.4); must be smaller than R_in_au"
        type: number
        exclusiveMinimum: 0
        default: 8.0
      zeta:
        description: "artificial viscosity parameter zeta (BF05's name for alpha) [-]"
        type: number
        minimum: 0
        maximum: 10
        default: 0.1
      av_beta:
        description: "quadratic viscosity beta on approaching pairs, damps the particle noise (BF05: 0) [-]"
        type: number
        minimum: 0
        maximum: 10
        default: 1.0
      av_switch:
        description: "switch on the beta term: 'balsara' (off in smooth shear flow) or 'none' (beta everywhere)"
        type: string
        enum: [balsara, none]
        default: balsara
      pressure_corrected:
        description: "start with pressure-corrected instead of Keplerian rotation [true/false] (BF05: false)"
        type: boolean
        default: false
      seed:
        description: "random seed of the particle placement [-]"
        type: integer
        minimum: 0
        default: 42

  relax:
    description: "relaxation of the gas disc alone, done once for all grain sizes (dustsph relax)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      duration:
        $ref: "#/$defs/time"
        description: "relaxation time [code units, yr or orbits at 100 au] (BF05: 8 orbits)"
        default: 8orbits
      dt_out:
        $ref: "#/$defs/time"
        description: "interval between restart snapshots of the relaxation [code units, yr or orbits]"
        default: 1orbit
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of the relax_gas job"
        default: {threads: 2, mem_mb: 2000, runtime: 30}

  initial_gas:
    description: >
      a relaxed gas disc to start the dust runs from, in place of setup_gas and relax_gas (rule import_gas:
      dustsph import --gas-only, with disc.zeta, disc.av_beta, disc.av_switch and physics applied;
      docs/phantom.md); off by default
    type: object
    additionalProperties: false
    default: {}
    properties:
      file:
        description: >
          a Phantom full dump (gas; the star as a sink, or Phantom's external point mass with `infile`) or a
          dustsph snapshot; its dust is left out; '' = set up and relax the disc of `disc` (default) [path]
        type: string
        default: ""
      infile:
        description: >
          the Phantom .in file of that run: the mass (mass1) and accretion radius (accradius1) of an
          external star (iexternalforce = 1), which dumps do not hold, rkill and the drag; '' = none [path]
        type: string
        default: ""

  dust:
    description: "the dust runs, one per grain size (dustsph add-dust, dustsph run)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      sizes:
        description: >
          grain radii as labels with a unit [nm, um, mm, cm, m or km], e.g. 1um, 100um, 1mm, 10cm, 1m, 10m;
          one run per label (BF05 low resolution: 1um ... 10m)
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: string
          description: "a grain radius: a positive number followed by a unit nm, um, mm, cm, m or km [length]"
          pattern: "^([0-9]+\\.?[0-9]*|\\.[0-9]+)(nm|um|mm|cm|m|km)$"
        default: [1um, 10um, 100um, 1mm, 1cm, 10cm, 1m, 10m]
      dust_fraction:
        description: "dust mass / total (gas + dust) mass at injection [-] (BF05: 0.01)"
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.01
      grain_density_gcc:
        description: "intrinsic grain density rho_int [g/cm^3] (BF05: 1)"
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 1.0
      duration:
        $ref: "#/$defs/time"
        description: "evolution after dust injection [code units, yr or orbits at 100 au] (BF05: 8 orbits)"
        default: 8orbits
      dt_out:
        $ref: "#/$defs/time"
        description: >
          interval between snapshots of a dust run [code units, yr or orbits]; every snapshot is reduced
          (Fig. 5 draws them all, Fig. 6 wants one at 400 yr after injection)
        default: 200yr
      drag:
        description: "drag integration scheme [implicit or explicit] (BF05: implicit, their appendix A)"
        type: string
        enum: [implicit, explicit]
        default: implicit
      backreaction:
        description: "drag of the dust on the gas [true/false] (BF05: false)"
        type: boolean
        default: false
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of each evolve_dust job"
        default: {threads: 1, mem_mb: 2000, runtime: 60}

  physics:
    description: >
      extra physics parameters passed to every simulation as `--set key=value` (see `dustsph params`;
      e.g. drag_kernel, hfact, courant, drag_max_substeps), with the units listed there
    type: object
    default: {}
    propertyNames:
      pattern: "^[A-Za-z_][A-Za-z0-9_]*$"
    additionalProperties:
      type: [number, string, boolean]

  reduce:
    description: "the grids of `dustsph reduce` (azimuthal averages, slices, profiles)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      nR:
        description: "radii of the (R, z) grid [-]"
        type: integer
        minimum: 4
        maximum: 4096
        default: 48
      nz:
        description: "heights of the (R, z) grid and of the edge-on slice [-]"
        type: integer
        minimum: 4
        maximum: 4096
        default: 40
      nxy:
        description: "pixels per side of the face-on slice [-]"
        type: integer
        minimum: 8
        maximum: 8192
        default: 96
      profile_radius_au:
        description: "radius of the vertical profiles (BF05 Fig. 5: 150) [au]"
        type: number
        exclusiveMinimum: 0
        default: 150.0
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of each reduce_dust job"
        default: {threads: 1, mem_mb: 2000, runtime: 30}
