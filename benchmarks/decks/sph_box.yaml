title: SPH step cost, 40 x 40 x 25 lattice of 1 mm concrete particles (benchmarks/sph_kernel.py's lattice)
# The whole explicit step through `arlequin run`, to compare with the kernel-only loop of
# benchmarks/sph_kernel.py on the same lattice, hourglass control and viscosity on.

materials:
  concrete:
    model: elastic
    density: 2300
    young: 30 GPa
    poisson: 0.22

parts:
  block:
    kind: sph
    material: concrete
    region:
      box: {min: [0, 0, 0], max: ["40 mm", "40 mm", "25 mm"]}
    spacing: 1 mm

initial:
  - velocity: ["exp(-0.025*(x*1000 - 20)**2)", 0, 0]

time:
  end: 10 us
  safety: 0.9

output:
  fields: null
  energy: {every: 1 us}
  probes:
    - {name: centre, point: ["20 mm", "20 mm", "12.5 mm"], quantity: velocity, component: x, every: 1 us}
