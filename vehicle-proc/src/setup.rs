//! The vehicle partition's tables, parsed and validated: what a
//! [`VehicleConfig`] means to this partition.
//!
//! The orchestrator hands over the raw `[vehicle]`, `[road]` and `[contact]`
//! tables; [`VehicleSetup::parse`] turns them into the typed parameters,
//! checks every range (errors name the dotted key and the allowed range),
//! applies `vehicle.mass_scale` and resolves relative file paths against the
//! scenario's directory. [`describe`] gives the vehicle's description without
//! instantiating it.

use interfaces::{
    validation::parse_table, Checker, ParamError, Tables, VehicleConfig, VehicleDescription,
};

use crate::contact::ContactParams;
use crate::params::{DriverParams, LateralOptions, SeatSpec, VehicleModel};
use crate::road::RoadParams;
use crate::slave::BuildError;

/// The vehicle, road and contact parameters of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleSetup {
    /// The model, `mass_scale` applied, an FMU's path resolved.
    pub model: VehicleModel,
    /// The road, a measured profile's path resolved.
    pub road: RoadParams,
    /// The tyre–deck contact.
    pub contact: ContactParams,
    /// Driver, friction, rolling resistance, seat (`[vehicle]` keys of any
    /// model with lateral dynamics; the seat of any 3-D truck).
    pub lateral: LateralOptions,
    /// The tables as understood (defaults filled in, paths as written).
    pub tables: Tables,
}

/// The `[vehicle]` keys every model with lateral dynamics takes.
const LATERAL_KEYS: [&str; 4] = ["driver", "tyre_road_friction", "rolling_resistance", "seat"];

/// Takes the lateral keys out of the `[vehicle]` table.
fn take_lateral(
    table: &mut serde_json::Value,
    errors: &mut Vec<ParamError>,
) -> (LateralOptions, Vec<&'static str>) {
    let mut o = LateralOptions::default();
    let mut given = Vec::new();
    let Some(m) = table.as_object_mut() else {
        return (o, given);
    };
    for key in LATERAL_KEYS {
        let Some(v) = m.remove(key) else { continue };
        given.push(key);
        let dotted = format!("vehicle.{key}");
        match key {
            "driver" => match parse_table::<DriverParams>(&dotted, Some(&v)) {
                Ok(d) => {
                    errors.extend(d.validate());
                    o.driver = d;
                }
                Err(e) => errors.push(e),
            },
            "seat" => match parse_table::<SeatSpec>(&dotted, Some(&v)) {
                Ok(seat) => {
                    let mut c = Checker::new("vehicle.seat");
                    if let Some(x) = seat.x_m {
                        c.range("x_m", x, -30.0, 30.0, false, "m from the body's centre");
                    }
                    c.range("y_m", seat.y_m, -3.0, 3.0, false, "m, + left");
                    c.range(
                        "height_m",
                        seat.height_m,
                        0.0,
                        6.0,
                        false,
                        "m above the road",
                    );
                    errors.extend(c.finish());
                    o.seat = seat;
                }
                Err(e) => errors.push(e),
            },
            _ => match v.as_f64() {
                Some(x) => {
                    let mut c = Checker::new("vehicle");
                    if key == "tyre_road_friction" {
                        c.range(key, x, 0.05, 2.0, false, "μ");
                        o.tyre_road_friction = x;
                    } else {
                        c.range(key, x, 0.0, 0.1, false, "rolling-resistance coefficient");
                        o.rolling_resistance = x;
                    }
                    errors.extend(c.finish());
                }
                None => errors.push(ParamError {
                    key: dotted,
                    value: v.to_string(),
                    allowed: "must be a number".into(),
                }),
            },
        }
    }
    (o, given)
}

fn to_value<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).expect("parameters serialise")
}

impl VehicleSetup {
    /// Parses and validates the partition's tables of `config`.
    pub fn parse(config: &VehicleConfig) -> Result<Self, BuildError> {
        let mut errors: Vec<ParamError> = Vec::new();
        let mut table = config
            .table("vehicle")
            .cloned()
            .unwrap_or_else(|| serde_json::Value::Object(serde_json::Map::new()));
        // `mass_scale` applies to every model: taken out before the model's
        // own (strict) parsing.
        let mass_scale = match table.as_object_mut().and_then(|m| m.remove("mass_scale")) {
            None => None,
            Some(v) => match v.as_f64() {
                Some(k) => {
                    let mut c = Checker::new("vehicle");
                    c.range("mass_scale", k, 0.01, 100.0, false, "factor on every mass");
                    errors.extend(c.finish());
                    Some(k)
                }
                None => {
                    errors.push(ParamError {
                        key: "vehicle.mass_scale".into(),
                        value: v.to_string(),
                        allowed: "must be a number (factor on every mass)".into(),
                    });
                    None
                }
            },
        };
        let (lateral, lateral_given) = take_lateral(&mut table, &mut errors);
        let model = parse_table::<VehicleModel>("vehicle", Some(&table)).map_err(|e| vec![e]);
        let road = parse_table::<RoadParams>("road", config.table("road")).map_err(|e| vec![e]);
        let contact =
            parse_table::<ContactParams>("contact", config.table("contact")).map_err(|e| vec![e]);
        let (model, road, contact) = match (model, road, contact) {
            (Ok(m), Ok(r), Ok(c)) => (m, r, c),
            (m, r, c) => {
                for e in [m.err(), r.err(), c.err()].into_iter().flatten() {
                    errors.extend(e);
                }
                return Err(BuildError::Invalid(errors));
            }
        };
        errors.extend(model.validate());
        errors.extend(road.validate());
        errors.extend(contact.validate());
        let truck = model.truck_3d();
        let has_lateral = truck
            .as_ref()
            .is_some_and(crate::params::Truck3dParams::has_lateral);
        for key in &lateral_given {
            let ok = if *key == "seat" {
                truck.is_some()
            } else {
                has_lateral
            };
            if !ok {
                errors.push(ParamError {
                    key: format!("vehicle.{key}"),
                    value: "given".into(),
                    allowed: if *key == "seat" {
                        format!("only 3-D trucks take a seat point; `{}` reports its first body's vertical acceleration as the seat's", model.name())
                    } else {
                        format!("model `{}` has no lateral dynamics (a built-in 3-D truck, or a truck-3d with every body's cg_height_m and every axle's cornering_stiffness)", model.name())
                    },
                });
            }
        }
        if let Some(t) = &truck {
            if lateral.seat.body >= t.bodies.len() {
                errors.push(ParamError {
                    key: "vehicle.seat.body".into(),
                    value: lateral.seat.body.to_string(),
                    allowed: format!("must be < {} (number of bodies)", t.bodies.len()),
                });
            }
        }
        let mut tables = Tables::new();
        let mut written = to_value(&model);
        if let (Some(k), Some(m)) = (mass_scale, written.as_object_mut()) {
            m.insert("mass_scale".into(), k.into());
        }
        if let (true, Some(m)) = (has_lateral, written.as_object_mut()) {
            m.insert("driver".into(), to_value(&lateral.driver));
            m.insert(
                "tyre_road_friction".into(),
                lateral.tyre_road_friction.into(),
            );
            m.insert(
                "rolling_resistance".into(),
                lateral.rolling_resistance.into(),
            );
            m.insert("seat".into(), to_value(&lateral.seat));
        }
        tables.insert("vehicle".into(), written);
        tables.insert("road".into(), to_value(&road));
        tables.insert("contact".into(), to_value(&contact));
        let mut model = model;
        if let Some(k) = mass_scale {
            match model.with_mass_scale(k) {
                Some(scaled) if errors.is_empty() => {
                    errors.extend(scaled.validate());
                    model = scaled;
                }
                Some(_) => {}
                None => errors.push(ParamError {
                    key: "vehicle.mass_scale".into(),
                    value: interfaces::validation::number(k),
                    allowed: format!(
                        "not available for model = \"{}\": its masses are its own parameters (set them in vehicle.parameters)",
                        model.name()
                    ),
                }),
            }
        }
        if !errors.is_empty() {
            return Err(BuildError::Invalid(errors));
        }
        if let VehicleModel::Fmu(p) = &mut model {
            p.fmu = config.resolve(&p.fmu).to_string_lossy().into_owned();
        }
        let mut road = road;
        if let Some(f) = &road.file {
            road.file = Some(config.resolve(f).to_string_lossy().into_owned());
        }
        Ok(Self {
            model,
            road,
            contact,
            lateral,
            tables,
        })
    }
}

/// The description of the vehicle `config` configures, without instantiating
/// it: the same as the slave's `info()` after instantiation, except that a
/// hosted FMU's static loads (which need an instance) are empty.
pub fn describe(config: &VehicleConfig) -> Result<VehicleDescription, BuildError> {
    let setup = VehicleSetup::parse(config)?;
    match &setup.model {
        VehicleModel::Fmu(p) => crate::fmu::describe(p, &setup, config),
        _ => Ok(crate::slave::BuiltinVehicle::description_of(&setup, config)?.0),
    }
}
