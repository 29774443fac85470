# HMMWV (M998) — the default vehicle of the speed model (docs/models/speed.md, Vehicle profile).
# Status tags: [F] fact from a cited source, [C] computed, [A] assumption to calibrate.
# Units are in the key names; ugvplan.models.vehicle converts everything to SI.
name: HMMWV
description: "M998 HMMWV; geometry from the Project Chrono HMMWV model"
steering: ackermann

mass_kg: 2359                 # [F] 5,200 lb M998 curb weight (fs-ortego78.tripod.com/hmmwv.htm); 2.34 t military-today.com
engine_power_kw: 111.9        # [F] 150 hp @ 3,600 rpm, 6.2 L diesel (tripod M998 data); military-today lists 130 hp
driveline_efficiency: 0.80    # [A] eta*P = 89.5 kW at the ground; matters only on climbs steeper than ~25 %
top_speed_kmh: 50             # [F] thesis planning top speed (on-road maximum 105-112 km/h)
track_m: 1.819                # [F] thesis; = Chrono HMMWV 2 x 35.815 in spindle offset
wheelbase_m: 3.378            # [F] Chrono HMMWV axles at x = +-1.688965 m (published data sheets quote ~3.30 m)
max_wheel_angle_deg: 36       # [F] thesis (Chrono steering model uses 30 deg) -> R_min = 4.649 m [C]
cg_height_m: 0.75             # [A] ~0.66-0.70 m from Chrono geometry, 0.75 m allows crew/payload -> SSF 1.213 [C]
gradeability_pct: 60          # [F] thesis; military-today.com
side_slope_max_pct: 40        # [F] military-today.com

# Height: the default visibility target (visibility.target_height_m overrides it).
height_m: 1.83                # [F] thesis: HMMWV ~1.83 m (72 in) overall height

# Informational, not used by the model (no obstacle data on 30 m cells):
base_width_m: 3.80            # [F] thesis "base width", meaning unclear (if a wheelbase: R_min 5.230 m)
ground_clearance_m: 0.41      # [F] 16 in (military.com)
overall_width_m: 2.16         # [F] military-today.com / tripod
overall_length_m: 4.57        # [F] military-today.com / tripod
tire_radius_m: 0.47           # [F] Chrono Fiala tire (37x12.5 R16.5)
tire_width_m: 0.318           # [F] Chrono Fiala tire
tire_section_height_m: 0.260  # [F] Chrono TMeasy tire
