# Small electric skid-steer UGV, Clearpath-Warthog class. Shows that nothing in the model is
# HMMWV-specific. Status tags: [F] fact from a cited source, [C] computed, [A] assumption.
# Geometry from the public warthog_description URDF (github.com/warthog-cpr/warthog);
# mass and speed from the manufacturer's public data sheet as commonly quoted; power,
# CG height and slope limits are assumptions to calibrate against the real vehicle.
name: small_ugv
description: "Warthog-class 4-wheel skid-steer electric UGV (about 280 kg)"
steering: skid

mass_kg: 280                  # [F/A] manufacturer figure as commonly quoted (data sheet not re-checked here)
engine_power_kw: 4.0          # [A] order of magnitude of two 48 V traction motors
driveline_efficiency: 0.75    # [A] motor + gearbox + chain losses
top_speed_kmh: 18             # [F/A] manufacturer top speed as commonly quoted (5 m/s)
track_m: 1.165                # [C] 2 x 0.5826 m differential-to-rover offset in the URDF/WMRDE model
wheelbase_m: 0.915            # [C] 2 x 0.457367 m axle x-offset in the warthog URDF
min_turn_radius_m: 0.0        # [A] skid steer turns in place: no kinematic turn limit
cg_height_m: 0.55             # [A] ~0.52 m body reference above the differential + 0.3 m wheel radius, loaded low
gradeability_pct: 60          # [A] conservative; soil traction binds first on most classes
side_slope_max_pct: 40        # [A]

tire_radius_m: 0.30           # [F] warthog URDF wheel_radius
tire_width_m: 0.25            # [F] warthog URDF wheel_width

# Height: the default visibility target (visibility.target_height_m overrides it).
height_m: 0.83                # [A] Warthog-class chassis height as commonly quoted; add any mast
