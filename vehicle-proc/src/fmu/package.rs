//! Writes a vbi vehicle `.fmu`: `modelDescription.xml`,
//! `binaries/x86_64-linux/vbi_vehicle.so` and `resources/vehicle.json`.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::layout::{FmuSpec, Layout, MODEL_IDENTIFIER};
use crate::slave::BuildError;

/// Why an FMU could not be written.
#[derive(thiserror::Error, Debug)]
pub enum ExportError {
    /// The vehicle description is invalid.
    #[error(transparent)]
    Vehicle(#[from] BuildError),
    /// The FMU's shared library was not found.
    #[error("the FMU library `{0}` does not exist: build it with `cargo build --release -p vbi-vehicle` (or set VBI_FMU_LIBRARY)")]
    MissingLibrary(PathBuf),
    /// Writing the archive failed.
    #[error("writing `{path}`: {message}")]
    Write {
        /// The archive.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// Writes the FMU of `spec` to `out`, with the shared library `library`.
pub fn export(spec: &FmuSpec, library: &Path, out: &Path) -> Result<Layout, ExportError> {
    let layout = Layout::new(spec)?;
    if !library.is_file() {
        return Err(ExportError::MissingLibrary(library.to_owned()));
    }
    let w = |e: &dyn std::fmt::Display| ExportError::Write {
        path: out.to_owned(),
        message: e.to_string(),
    };
    let so = std::fs::read(library).map_err(|e| w(&e))?;
    let file = std::fs::File::create(out).map_err(|e| w(&e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let entries: [(String, Vec<u8>); 3] = [
        (
            "modelDescription.xml".into(),
            layout.model_description().into_bytes(),
        ),
        (format!("binaries/x86_64-linux/{MODEL_IDENTIFIER}.so"), so),
        (
            "resources/vehicle.json".into(),
            serde_json::to_string_pretty(spec)
                .expect("serialisable")
                .into_bytes(),
        ),
    ];
    for (name, bytes) in entries {
        zip.start_file(name, opts).map_err(|e| w(&e))?;
        zip.write_all(&bytes).map_err(|e| w(&e))?;
    }
    zip.finish().map_err(|e| w(&e))?;
    Ok(layout)
}

/// What an export wrote.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ExportSummary {
    /// The `.fmu` file.
    pub fmu: String,
    /// The exported model's name.
    pub model: String,
    /// Contact points.
    pub contacts: usize,
    /// Parameter names.
    pub parameters: Vec<String>,
    /// `instantiationToken`.
    pub instantiation_token: String,
    /// Whether the FMU offers FMU-state get/set/serialize.
    pub can_get_and_set_state: bool,
}

/// Exports the vehicle of a configuration (`[vehicle]` and `[contact]`; any
/// built-in model) as an FMU. Built-in 3-D trucks are exported from their
/// `truck-3d` description, so that every body, axle and wheel parameter is an
/// FMU parameter.
pub fn export_config(
    config: &interfaces::VehicleConfig,
    library: &Path,
    out: &Path,
    can_get_and_set_state: bool,
) -> Result<ExportSummary, ExportError> {
    let setup = crate::setup::VehicleSetup::parse(config)?;
    if matches!(setup.model, crate::params::VehicleModel::Fmu(_)) {
        return Err(ExportError::Vehicle(BuildError::Fmu(
            "the scenario's vehicle is already an FMU".into(),
        )));
    }
    let model = setup
        .model
        .truck_3d()
        .map_or_else(|| setup.model.clone(), crate::params::VehicleModel::Truck3d);
    let spec = FmuSpec {
        model,
        contact: setup.contact.clone(),
        gravity_mps2: config.gravity_mps2,
        can_get_and_set_state,
    };
    let layout = export(&spec, library, out)?;
    Ok(ExportSummary {
        fmu: out.display().to_string(),
        model: spec.model.name().to_owned(),
        contacts: layout.contacts.len(),
        parameters: layout.parameters.iter().map(|p| p.name.clone()).collect(),
        instantiation_token: layout.token,
        can_get_and_set_state,
    })
}
