title: 15 g ogive at 664 m/s into a high-strength concrete slab (paper Table 3), quarter model
# Zhang, Shim, Lu & Chew (2005), as the paper (Chuzel-Marmot, Combescure, Ortiz 2007) reports it:
# a 15 g, 12.6 mm ogive-nosed steel projectile at 664 m/s, normal impact, on a high-strength
# concrete slab; experiment (mean of 2 tests): depth of penetration 31.75 mm, front-face crater
# diameter 63.5 mm (../shared/reference/paper_tables.yaml, table3_slab_impact).
#
# What it gives (benchmarks/impact.md, benchmarks/impact_strength.md): at the default 2 mm a
# depth of penetration of 28.7 mm and a crater of 61.9 mm, within 10 % of the experiment, but
# not a converged answer. At 1.5 and 1 mm it gives 24.0 and 21.5 mm, and the resistance comes
# from stresses far above any strength surface of concrete. With `strength` (a bound on them)
# the depth converges at 46-50 mm. Read the 2 mm agreement with that in mind.
#
# The choices this deck makes, each with its reason (benchmarks/impact.md measures what each
# one does to the answer):
#
# * Slab size: the transcription reads 300 x 170 x 150 mm. A slab's smallest dimension is its
#   thickness: a 300 x 170 mm face (x, y) and 150 mm thick (z), struck at the centre of the face.
#   The struck face is z = 150 mm, the rear face z = 0.
# * Quarter model: the planes x = 0 and y = 0 contain the shot line, and the scene is symmetric
#   about both (normal impact at the face centre, a projectile of revolution that does not rotate).
#   They are true symmetry planes: the particles near them interact with their mirror images; the
#   projectile's mass is the whole body's (the program keeps its quarter).
# * Slab support: the rear face rests on a rigid support (normal velocity held at z = 0), the
#   lateral faces are free. The paper does not say how the slab was held; the projectile stops
#   within a quarter of the thickness, and the stress wave reaches the rear face and comes back to
#   the crater in 2 x 150 mm / 3.9 km/s = 77 us, so the support acts late in the penetration (the
#   free rear is in the sensitivity table).
# * Projectile: a rigid tangent ogive of 12.6 mm diameter with a calibre-radius head crh = 3, a
#   common nose of small-calibre penetration projectiles (the paper gives the nose as "ogive"
#   only; crh 2 is in the sensitivity table); total length 24.8 mm, the length at which a solid
#   steel body of this shape (7850 kg/m^3) weighs 15 g; the mass is given as 15 g in any case.
#   Rigid: a hardened steel projectile at 664 m/s into concrete keeps its shape (the NDRC and
#   Forrestal formulas make the same assumption). It starts 0.5 mm above the face.
# * SPH only where the concrete breaks: a 60 x 60 x 60 mm quarter block under the impact point
#   (a 120 mm wide, 60 mm deep core in the full slab: about twice the crater diameter and the
#   depth of penetration of the experiment); FE elsewhere (hexahedra of 5 mm), with an overlap
#   of one element layer around the core, where the SPH zone carries the paper's weight 0.999.
#   60 mm is a whole number of spacings for every spacing of the convergence study (2, 1.5 and
#   1 mm) and of elements: the lattice then starts half a spacing from the symmetry planes (no
#   slit along them) and covers the overlap elements exactly (a 50 mm core at 1.5 mm did
#   neither: the builder warns of both).
#   The FE zone stays elastic: the `fe_damage` guard (default warn) says so if it is strained
#   past the damage threshold. It does warn here, once: the compressive wave reaches
#   1.02 x kappa0 (the onset of damage, far below the crater's D >= 0.99) in the element just
#   below the core at 32 us. A core 90 mm deep gives the same depth of penetration to 1 um and
#   the same crater; the guard then warns at the front face, 57.5 mm from the axis, at 39 us
#   (1.02 x kappa0): the weak damage of the wave spreads beyond any core of this cost, while
#   the figures measured do not move (benchmarks/impact.md).
# * Concrete: the paper's high-strength concrete, f_t = 19.3 MPa, f_c = 115 MPa, E = 30 GPa,
#   nu = 0.22, rho = 2300 kg/m^3, as Mazars damage with the paper's dynamic equivalent strain
#   and its delay a = 1, tau_c = 8 us. kappa0 = f_t / E. With the dynamic equivalent strain,
#   eps~ = (1 + 2 nu^2) e in uniaxial tension and 2 sqrt(2) nu |e| in uniaxial compression, so
#   the A/B factors calibrated for Mazars' strain do not give the strengths: B_t = 978.32 and
#   B_c = 199.670 (A_t = 1, A_c = 1.2 held, METHOD.md section 8) put the uniaxial static peaks at
#   19.3 MPa and 115 MPa (tests/unit/test_mazars.py, CALIBRATIONS["dynamic"], and
#   tests/regression/test_slab_impact_deck.py checks this deck's values give them).
#   critical_damage 0.99 (METHOD.md section 7: close to 1).
# * Fragmentation: a bond breaks when both its particles reach the critical damage and it
#   stretches (METHOD.md section 6); particles no longer bonded repel by self-contact.
# * SPH numerics: the zone's documented defaults (cubic spline, h = spacing, hourglass 1.0,
#   viscosity 0.06 / 1.5, the usual bulk-viscosity magnitudes of explicit shock codes).
# * Contact: the projectile on the core's particles and on the slab's FE nodes (a projectile
#   that leaves the core, at speeds above 1000 m/s, then meets the elastic slab instead of
#   passing through it; at 664 m/s no node is reached, the figures are those without it).
#   Penalty, stiffness auto (arlequin/contact/penalty.py), frictionless: steel on
#   concrete has a dynamic friction coefficient of order 0.1-0.2 at these speeds, and the sliding
#   distance is one nose length; friction 0.2 is in the sensitivity table.
# * Time: end 150 us, long enough for the projectile to stop (about 2 x DOP / v = 96 us at a
#   constant deceleration) and for the damage, delayed by tau_c = 8 us, to settle. Safety 0.9.
# * Crater measures: the struck face z = 150 mm; a face particle belongs to the crater when it
#   is fully damaged (D >= 0.99, the damage at which its bonds break: the fragmented material) or
#   ejected from the face.

materials:
  hsc:
    model: mazars
    density: 2300
    young: 30 GPa
    poisson: 0.22
    tensile_strength: 19.3 MPa
    At: 1.0
    Bt: 978.32
    Ac: 1.2
    Bc: 199.670
    beta: 1.06
    equivalent_strain: dynamic
    delay: {a: 1.0, tau_c: 8 us}
    critical_damage: 0.99
  hsc_elastic: {model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}
  steel: {model: rigid, density: 7850}

parts:
  projectile:
    kind: rigid
    material: steel
    shape: {ogive: {diameter: 12.6 mm, crh: 3.0, length: 24.8 mm}}
    mass: 15 g
    tip: [0, 0, "150.5 mm"]
    axis: [0, 0, -1]
    velocity: [0, 0, -664]
  core:
    kind: sph
    material: hsc
    region: {box: {min: [0, 0, "90 mm"], max: ["60 mm", "60 mm", "150 mm"]}}
    spacing: 2 mm
    fracture: {criterion: damage}
  slab:
    kind: fe
    material: hsc_elastic
    mesh:
      box: {min: [0, 0, 0], max: ["150 mm", "85 mm", "150 mm"], cells: [30, 17, 30]}
      without:
        - box: {min: [0, 0, "95 mm"], max: ["55 mm", "55 mm", "150 mm"]}
    element: hex8_reduced

couplings:
  - parts: [slab, core]
    weights: {core: 0.999, slab: 0.001}

constraints:
  - {symmetry: x, where: {plane: {x: 0}}}
  - {symmetry: y, where: {plane: {y: 0}}}
  - {symmetry: z, where: {plane: {z: 0}}, parts: [slab]}

contacts:
  - {parts: [projectile, core]}
  - {parts: [projectile, slab]}   # its nodes: a nose that leaves the core meets the elastic slab
  - {parts: [core, core]}

time: {end: 150 us, safety: 0.9}

output:
  fields: {every: 10 us, variables: [displacement, velocity, stress, damage, broken_bonds]}
  probes:
    - {name: tip_velocity, point: [0, 0, "150.5 mm"], part: projectile, quantity: velocity, component: z}
    - {name: tip_displacement, point: [0, 0, "150.5 mm"], part: projectile, quantity: displacement, component: z}
  crater: {target: core, face: {plane: {z: "150 mm"}}, projectile: projectile, damage_threshold: 0.99}

reference:
  crater:
    depth_of_penetration: 31.75 mm
    crater_diameter: 63.5 mm
    rtol: 0.10
