//! Lateral vehicle dynamics on a flat rigid road: a steady circular turn
//! reached by the driver from an offset start, checked against the closed
//! forms — the centripetal force `m v²/R` from the tyres, the wheel-load
//! transfer `m a_y h` across the axles, the linear bicycle model's
//! understeer gradient — and the refusals: a radius the vehicle cannot
//! follow, driver gains that make the closed loop unstable.

use interfaces::{CoSimSlave, ContactLoads, DeckResponse, PathGeometry, Ticks, VehicleConfig};
use serde_json::json;
use vehicle_proc::BuiltinVehicle;

const G: f64 = 9.81;
/// Body: 10 t, centre of mass 1.2 m high, 1.5 m behind the front axle and
/// 2.5 m ahead of the rear (wheelbase 4 m); 400 kg unsprung per wheel 0.5 m
/// high; half track 1.0 m; cornering stiffness per wheel 1.2e5 (front) and
/// 1.5e5 N/rad (rear).
const BODY_KG: f64 = 10_000.0;
const CG_M: f64 = 1.2;
const WHEEL_KG: f64 = 400.0;
const WHEEL_H_M: f64 = 0.5;
const HALF_TRACK_M: f64 = 1.0;
const X_FRONT_M: f64 = 1.5;
const X_REAR_M: f64 = -2.5;
const C_FRONT: f64 = 1.2e5;
const C_REAR: f64 = 1.5e5;

fn truck(extra: serde_json::Value) -> serde_json::Value {
    let axle = |x: f64, c: f64| {
        json!({"body": 0, "x": x, "half_track": HALF_TRACK_M, "unsprung_mass": WHEEL_KG,
               "suspension_stiffness": 3.0e5, "suspension_damping": 1.0e4,
               "tyre_stiffness": 1.0e6, "tyre_damping": 2000.0,
               "cornering_stiffness": c, "roll_centre_height_m": 0.7,
               "wheel_centre_height_m": WHEEL_H_M})
    };
    let mut v = json!({
        "model": "truck-3d",
        "bodies": [{"name": "body", "mass": BODY_KG, "pitch_inertia": 3.0e4,
                    "roll_inertia": 6.0e3, "yaw_inertia": 3.2e4, "cg_height_m": CG_M}],
        "axles": [axle(X_FRONT_M, C_FRONT), axle(X_REAR_M, C_REAR)],
    });
    for (k, x) in extra.as_object().expect("object") {
        v[k] = x.clone();
    }
    v
}

fn config(vehicle: serde_json::Value, speed: f64, radius: f64) -> VehicleConfig {
    VehicleConfig {
        tables: [("vehicle".to_string(), vehicle)].into(),
        base_dir: None,
        speed_mps: speed,
        front_axle_start_m: 0.0,
        gravity_mps2: G,
        path_m: [-50.0, 2000.0],
        lane_offset_m: 0.0,
        path: PathGeometry {
            curvature_1pm: 1.0 / radius,
        },
    }
}

/// Steps the vehicle on a rigid deck for `seconds` at 5 ms and returns the
/// contact loads of the last `keep` steps.
fn drive(v: &mut BuiltinVehicle, seconds: f64, keep: usize) -> Vec<ContactLoads> {
    let deck = DeckResponse {
        count: v.info().contacts.len() as u32,
        ..DeckResponse::default()
    };
    let _ = v.enter_initialization_mode(Ticks::ZERO).expect("init");
    v.set_inputs(&deck).expect("inputs");
    let _ = v.exit_initialization_mode().expect("exit init");
    let dt = Ticks::from_seconds(0.005).expect("step");
    let steps = (seconds / 0.005).round() as usize;
    let mut t = Ticks::ZERO;
    let mut out = Vec::new();
    for k in 0..steps {
        v.set_inputs(&deck).expect("inputs");
        let _ = v.do_step(t, dt).expect("step");
        t = t.plus(dt);
        if k + keep >= steps {
            let mut o = ContactLoads::default();
            v.get_outputs(&mut o).expect("outputs");
            out.push(o);
        }
    }
    out
}

fn total_mass() -> f64 {
    BODY_KG + 4.0 * WHEEL_KG
}

#[test]
fn steady_turn_carries_the_centripetal_force_and_the_load_transfer_m_ay_h() {
    let (speed, radius) = (20.0, 100.0);
    // Start 0.3 m left of the lane: the driver steers onto it.
    let cfg = config(
        truck(json!({"driver": {"initial_offset_m": 0.3}})),
        speed,
        radius,
    );
    let mut v = BuiltinVehicle::new(&cfg).expect("vehicle");
    let last = drive(&mut v, 60.0, 200);
    let end = last.last().expect("samples");
    let first = &last[0];
    let a_y = speed * speed / radius;
    let m = total_mass();
    // Settled: on the lane, not drifting.
    // The driver's feed-forward is this steady turn: no offset remains.
    let e = end.monitor.lateral_offset_m;
    eprintln!("tracking error after 60 s: {e:.3e} m");
    assert!(e.abs() < 1e-3, "tracking error {e} m");
    assert!(
        (e - first.monitor.lateral_offset_m).abs() < 1e-6,
        "still drifting"
    );
    assert!((end.monitor.body_lateral_acceleration_mps2 / a_y - 1.0).abs() < 1e-6);
    assert!((end.monitor.body_yaw_rate_radps / (speed / radius) - 1.0).abs() < 1e-6);
    // The tyres push the deck outward (right) with m v²/R.
    let lateral: f64 = end.lateral_forces().iter().sum();
    assert!(
        (lateral / (-m * a_y) - 1.0).abs() < 1e-6,
        "Σ F_y on the deck {lateral} N vs −m v²/R = {} N",
        -m * a_y
    );
    // Vertical: the weight; across the axles the overturning moment m a_y h.
    let down: f64 = end.forces().iter().sum();
    assert!((down / (m * G) - 1.0).abs() < 1e-9, "{down} vs {}", m * G);
    let mut wheel = [0.0; 4];
    for (p, f) in end.points[..end.count as usize].iter().zip(end.forces()) {
        wheel[p.wheel_id as usize] += f;
    }
    // Wheels: axle by axle, left then right; a left turn loads the right.
    let transfer = ((wheel[1] - wheel[0]) + (wheel[3] - wheel[2])) * HALF_TRACK_M;
    let h = (BODY_KG * CG_M + 4.0 * WHEEL_KG * WHEEL_H_M) / m;
    let expected = m * a_y * h;
    eprintln!(
        "load transfer moment {transfer:.1} N·m vs m a_y h = {expected:.1} N·m; wheels {wheel:?}"
    );
    assert!(
        (transfer / expected - 1.0).abs() <= 0.005,
        "{transfer} vs {expected}"
    );
}

#[test]
fn understeer_gradient_is_the_bicycle_models() {
    // Small lateral acceleration (0.05 m/s²): the linear range of the tyres.
    let (speed, radius) = (20.0, 8000.0);
    let cfg = config(
        truck(json!({"driver": {"initial_offset_m": 0.1}})),
        speed,
        radius,
    );
    let mut v = BuiltinVehicle::new(&cfg).expect("vehicle");
    let last = drive(&mut v, 60.0, 200);
    let end = last.last().expect("samples");
    assert!((end.monitor.steer_angle_rad - last[0].monitor.steer_angle_rad).abs() < 1e-9);
    let a_y = speed * speed / radius;
    let wheelbase = X_FRONT_M - X_REAR_M;
    // Static axle loads (body share by the lever rule, plus the wheels) and
    // axle cornering stiffnesses: K = W_f/C_f − W_r/C_r, rad per g.
    let w_f = G * (BODY_KG * -X_REAR_M / wheelbase + 2.0 * WHEEL_KG);
    let w_r = G * (BODY_KG * X_FRONT_M / wheelbase + 2.0 * WHEEL_KG);
    let k_formula = w_f / (2.0 * C_FRONT) - w_r / (2.0 * C_REAR);
    // The path of body 0's centre has radius R − e.
    let r = radius - end.monitor.lateral_offset_m;
    let k_measured = (end.monitor.steer_angle_rad - wheelbase / r) / (a_y / G);
    eprintln!("understeer gradient {k_measured:.6} vs {k_formula:.6} rad/g");
    assert!(
        (k_measured / k_formula - 1.0).abs() <= 0.01,
        "{k_measured} vs {k_formula}"
    );
}

#[test]
fn a_radius_the_vehicle_cannot_follow_is_refused_with_the_numbers() {
    let speed = 20.0;
    let probe = BuiltinVehicle::new(&config(truck(json!({})), speed, 1.0e9)).expect("vehicle");
    let limits = probe.info().lateral_limits.clone().expect("lateral limits");
    let left = limits.lateral_acceleration_mps2[1];
    eprintln!("{limits:?}");
    // Friction-limited: below μ g, and not far below (load transfer and the
    // unequal axle loads make one axle saturate first).
    assert!(left > 0.5 * 0.8 * G && left <= 0.8 * G * 1.0001, "{left}");
    assert!(limits.reason[1].contains("slides") || limits.reason[1].contains("rolls over"));
    for (factor, ok) in [(0.97, true), (1.03, false)] {
        let radius = speed * speed / (factor * left);
        let mut v = BuiltinVehicle::new(&config(truck(json!({})), speed, radius)).expect("build");
        let r = v.enter_initialization_mode(Ticks::ZERO);
        assert_eq!(r.is_ok(), ok, "a_y = {factor} × limit: {r:?}");
        if let Err(e) = r {
            let text = e.to_string();
            assert!(
                text.contains("cannot hold the steady turn") && text.contains("m/s²"),
                "{text}"
            );
        }
    }
}

#[test]
fn unstable_driver_gains_are_refused_at_load_with_the_key() {
    // Swap the axles' grip: front 1.5e5, rear 0.6e5 N/rad per wheel makes the
    // truck oversteer, K = W_f/C_f − W_r/C_r = −0.14 rad/g, unstable on its
    // own above v_crit = √(g L/|K|) ≈ 16.7 m/s.
    let oversteer = |driver: serde_json::Value| {
        let mut v = truck(json!({"driver": driver}));
        v["axles"][0]["cornering_stiffness"] = json!(1.5e5);
        v["axles"][1]["cornering_stiffness"] = json!(0.6e5);
        v
    };
    // A driver too weak to hold it at 25 m/s is refused, naming the key.
    let err = BuiltinVehicle::new(&config(oversteer(json!({"gain": 0.001})), 25.0, 1000.0))
        .expect_err("an unstable closed loop");
    let text = format!("{err}");
    eprintln!("{text}");
    assert!(
        text.contains("vehicle.driver.gain") && text.contains("unstable"),
        "{text}"
    );
    // A gain inside the stable range the message reports is accepted.
    let (lo, hi) = stable_range(&text);
    assert!(lo > 0.001 && lo < hi, "{lo} … {hi}");
    let inside = (lo * hi).sqrt();
    BuiltinVehicle::new(&config(oversteer(json!({"gain": inside})), 25.0, 1000.0))
        .expect("a gain in the reported stable range");
    // The defaults are stable at every speed of the sweep.
    for kmh in [20.0, 40.0, 60.0, 80.0] {
        BuiltinVehicle::new(&config(truck(json!({})), kmh / 3.6, 180.0)).expect("default driver");
    }
}

#[test]
fn straight_lane_with_lateral_dynamics_is_the_vertical_model_bit_for_bit() {
    // A rough road with different left and right tracks rolls the body; on a
    // straight lane nothing pushes sideways, so the lateral parameters must
    // not change a bit of the vertical response, and the horizontal forces
    // are zero.
    let road = json!({"profile": "iso8608", "class": "C", "seed": 3, "harmonics": 300,
                      "tracks": "independent"});
    let run = |vehicle: serde_json::Value| {
        let mut cfg = config(vehicle, 15.0, f64::INFINITY);
        cfg.tables.insert("road".into(), road.clone());
        let mut v = BuiltinVehicle::new(&cfg).expect("vehicle");
        let lateral = v.info().lateral_limits.is_some();
        (lateral, drive(&mut v, 3.0, 600))
    };
    let mut vertical_only = truck(json!({}));
    for b in vertical_only["bodies"].as_array_mut().expect("bodies") {
        for k in ["cg_height_m", "yaw_inertia"] {
            b.as_object_mut().expect("body").remove(k);
        }
    }
    for a in vertical_only["axles"].as_array_mut().expect("axles") {
        for k in [
            "cornering_stiffness",
            "roll_centre_height_m",
            "wheel_centre_height_m",
        ] {
            a.as_object_mut().expect("axle").remove(k);
        }
    }
    let (lat_a, a) = run(truck(json!({})));
    let (lat_b, b) = run(vertical_only);
    assert!(lat_a && !lat_b);
    let mut roll = 0.0f64;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.forces(), y.forces());
        assert_eq!(
            x.monitor.body_acceleration_mps2,
            y.monitor.body_acceleration_mps2
        );
        assert_eq!(x.monitor.body_roll_rad, y.monitor.body_roll_rad);
        assert!(x.lateral_forces().iter().all(|&f| f == 0.0));
        assert!(x.longitudinal_forces().iter().sum::<f64>().abs() < 1e-9);
        assert_eq!(x.monitor.lateral_offset_m, 0.0);
        roll = roll.max(x.monitor.body_roll_rad.abs());
    }
    assert!(roll > 1e-5, "the road rolls the body ({roll} rad)");
}

/// The `… stable for gain ≈ lo … hi` range of a driver-gain error.
fn stable_range(text: &str) -> (f64, f64) {
    let tail = text
        .split("stable for gain ≈ ")
        .nth(1)
        .expect("a stable range");
    let mut it = tail.split(" … ");
    let lo = it
        .next()
        .and_then(|x| x.trim().parse().ok())
        .expect("lower gain");
    let hi = it
        .next()
        .and_then(|x| x.split(|c: char| !(c.is_ascii_digit() || c == '.')).next())
        .and_then(|x| x.parse().ok())
        .expect("upper gain");
    (lo, hi)
}
