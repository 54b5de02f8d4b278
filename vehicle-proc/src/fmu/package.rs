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
    #[error("the FMU library `{0}` does not exist: build it with `cargo build --release -p vbi-vehicle-fmu` (or set VBI_FMU_LIBRARY)")]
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
