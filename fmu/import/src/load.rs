//! Loading an FMU: its modelDescription.xml and its shared library.

use std::path::{Path, PathBuf};

use modeldesc::xml::{self, ReadDescription};

use crate::fmi2::Fmi2Binding;

/// An FMU could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The archive is not a zip file or misses an entry.
    #[error("{path}: {message}")]
    Archive {
        /// The archive.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// modelDescription.xml cannot be read.
    #[error("{path}: {source}")]
    Description {
        /// The file.
        path: PathBuf,
        /// Why.
        source: xml::ReadError,
    },
    /// The shared library cannot be loaded.
    #[error("{path}: {source}")]
    Library {
        /// The library.
        path: PathBuf,
        /// Why.
        source: libloading::Error,
    },
    /// The library lacks an fmi2 function.
    #[error("{path}: the library does not export {function}")]
    MissingFunction {
        /// The library.
        path: PathBuf,
        /// The function.
        function: &'static str,
    },
}

/// A loaded FMU.
pub struct Fmu {
    pub(crate) binding: Fmi2Binding,
    description: ReadDescription,
    library: PathBuf,
    _unpacked: Option<tempfile::TempDir>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("model", &self.description.model_name)
            .field("library", &self.library)
            .finish()
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LoadError + '_ {
    move |source| LoadError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The platform directory of binaries/ for this host (FMI 2.0, section 2.1.8).
#[cfg(not(windows))]
pub const PLATFORM: &str = "linux64";
/// The platform directory of binaries/ for this host (FMI 2.0, section 2.1.8).
#[cfg(windows)]
pub const PLATFORM: &str = "win64";

/// The file name of an FMU's library in `binaries/<PLATFORM>/`:
/// `<model_identifier>.so` on Linux, `<model_identifier>.dll` on Windows.
pub fn library_file_name(model_identifier: &str) -> String {
    format!("{model_identifier}{}", std::env::consts::DLL_SUFFIX)
}

impl Fmu {
    /// Loads `path`: a `.fmu` archive (unpacked into a temporary directory kept
    /// while the `Fmu` lives), an unpacked FMU directory, or a shared library
    /// inside an unpacked FMU (`binaries/<PLATFORM>/X.so` or `X.dll`, the description two
    /// directories up).
    pub fn load(path: impl AsRef<Path>) -> Result<std::sync::Arc<Self>, LoadError> {
        let path = path.as_ref();
        if path.is_dir() {
            return Self::load_unpacked(path, None).map(std::sync::Arc::new);
        }
        if path.extension().is_some_and(|e| e == "fmu") {
            let dir = tempfile::Builder::new()
                .prefix("fmu-")
                .tempdir()
                .map_err(io(path))?;
            let file = std::fs::File::open(path).map_err(io(path))?;
            let archive_error = |e: zip::result::ZipError| LoadError::Archive {
                path: path.to_owned(),
                message: e.to_string(),
            };
            zip::ZipArchive::new(file)
                .map_err(archive_error)?
                .extract(dir.path())
                .map_err(archive_error)?;
            let root = dir.path().to_owned();
            return Self::load_unpacked(&root, Some(dir)).map(std::sync::Arc::new);
        }
        let suffix = std::env::consts::DLL_EXTENSION;
        if path.extension().is_none_or(|e| e != suffix) {
            return Err(LoadError::Archive {
                path: path.to_owned(),
                message: format!(
                    "not an FMU: expected a .fmu archive, an unpacked FMU directory or its \
                     binaries/{PLATFORM}/<model>.{suffix}"
                ),
            });
        }
        let root = path
            .parent()
            .and_then(Path::parent)
            .and_then(Path::parent)
            .ok_or_else(|| LoadError::Archive {
                path: path.to_owned(),
                message: "a bare library must sit in binaries/<platform>/ of an unpacked FMU".into(),
            })?;
        let description = Self::read_description(root)?;
        Self::open(path.to_owned(), description, None).map(std::sync::Arc::new)
    }

    fn read_description(root: &Path) -> Result<ReadDescription, LoadError> {
        let md_path = root.join("modelDescription.xml");
        let text = std::fs::read_to_string(&md_path).map_err(io(&md_path))?;
        xml::read(&text).map_err(|source| LoadError::Description {
            path: md_path,
            source,
        })
    }

    fn load_unpacked(root: &Path, unpacked: Option<tempfile::TempDir>) -> Result<Self, LoadError> {
        let description = Self::read_description(root)?;
        if description.model_identifier.is_empty() {
            return Err(LoadError::Archive {
                path: root.join("modelDescription.xml"),
                message: "no <CoSimulation> element: not a Co-Simulation FMU".into(),
            });
        }
        let library = root
            .join("binaries")
            .join(PLATFORM)
            .join(library_file_name(&description.model_identifier));
        Self::open(library, description, unpacked)
    }

    fn open(
        library: PathBuf,
        description: ReadDescription,
        unpacked: Option<tempfile::TempDir>,
    ) -> Result<Self, LoadError> {
        // SAFETY: loading a library runs its initialisers; an FMU's are trusted as
        // any FMI master trusts them.
        let binding = unsafe { Fmi2Binding::new(&library) }.map_err(|source| LoadError::Library {
            path: library.clone(),
            source,
        })?;
        let fmu = Self {
            binding,
            description,
            library,
            _unpacked: unpacked,
        };
        fmu.check_functions()?;
        Ok(fmu)
    }

    fn check_functions(&self) -> Result<(), LoadError> {
        let b = &self.binding;
        let present = [
            ("fmi2GetVersion", b.fmi2GetVersion.is_ok()),
            ("fmi2Instantiate", b.fmi2Instantiate.is_ok()),
            ("fmi2FreeInstance", b.fmi2FreeInstance.is_ok()),
            ("fmi2SetupExperiment", b.fmi2SetupExperiment.is_ok()),
            (
                "fmi2EnterInitializationMode",
                b.fmi2EnterInitializationMode.is_ok(),
            ),
            ("fmi2ExitInitializationMode", b.fmi2ExitInitializationMode.is_ok()),
            ("fmi2Terminate", b.fmi2Terminate.is_ok()),
            ("fmi2Reset", b.fmi2Reset.is_ok()),
            ("fmi2GetReal", b.fmi2GetReal.is_ok()),
            ("fmi2SetReal", b.fmi2SetReal.is_ok()),
            ("fmi2GetInteger", b.fmi2GetInteger.is_ok()),
            ("fmi2SetInteger", b.fmi2SetInteger.is_ok()),
            ("fmi2GetBoolean", b.fmi2GetBoolean.is_ok()),
            ("fmi2SetBoolean", b.fmi2SetBoolean.is_ok()),
            ("fmi2DoStep", b.fmi2DoStep.is_ok()),
        ];
        match present.iter().find(|(_, ok)| !ok) {
            Some((function, _)) => Err(LoadError::MissingFunction {
                path: self.library.clone(),
                function,
            }),
            None => Ok(()),
        }
    }

    /// The model description as read.
    pub fn description(&self) -> &ReadDescription {
        &self.description
    }

    /// The shared library's path.
    pub fn library(&self) -> &Path {
        &self.library
    }

    /// The raw fmi-sys binding (for calls this crate does not wrap).
    pub fn binding(&self) -> &Fmi2Binding {
        &self.binding
    }

    fn vr(&self, name: &str, ty: &str) -> Option<u32> {
        self.description
            .variables
            .iter()
            .find(|v| v.name == name && v.var_type == ty)
            .map(|v| v.value_reference)
    }

    /// The value reference of the Real variable `name`.
    pub fn real_vr(&self, name: &str) -> Option<u32> {
        self.vr(name, "Real")
    }

    /// The value reference of the Integer variable `name`.
    pub fn integer_vr(&self, name: &str) -> Option<u32> {
        self.vr(name, "Integer")
    }

    /// The value reference of the Boolean variable `name`.
    pub fn boolean_vr(&self, name: &str) -> Option<u32> {
        self.vr(name, "Boolean")
    }
}

/// Lays out an unpacked FMU in a new temporary directory: `modelDescription.xml`
/// with `model_description` and `binaries/<PLATFORM>/<model_identifier>.so` (`.dll`) copied from
/// `library` — what a freshly built cdylib needs to be loaded with [`Fmu::load`]
/// before it is zipped (the crates' own tests and benchmarks use it).
pub fn unpacked_from_library(
    model_description: &str,
    model_identifier: &str,
    library: &Path,
) -> std::io::Result<tempfile::TempDir> {
    let dir = tempfile::tempdir()?;
    write_unpacked(dir.path(), model_description, model_identifier, library)?;
    Ok(dir)
}

/// [`unpacked_from_library`] into the directory `dir`, made afresh (what was in it
/// is removed): for a directory that must outlive every handle, such as one test
/// binary's, which a `TempDir` in a static would leave behind.
pub fn write_unpacked(
    dir: &Path,
    model_description: &str,
    model_identifier: &str,
    library: &Path,
) -> std::io::Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    let bin = dir.join("binaries").join(PLATFORM);
    std::fs::create_dir_all(&bin)?;
    std::fs::write(dir.join("modelDescription.xml"), model_description)?;
    std::fs::copy(library, bin.join(library_file_name(model_identifier)))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_not_an_fmu_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let text = dir.path().join("notes.txt");
        std::fs::write(&text, "hello").unwrap();
        let err = Fmu::load(&text).unwrap_err().to_string();
        assert!(err.contains("not an FMU"), "{err}");
        let fake = dir.path().join("fake.fmu");
        std::fs::write(&fake, "not a zip").unwrap();
        assert!(matches!(Fmu::load(&fake).unwrap_err(), LoadError::Archive { .. }));
        let err = Fmu::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("modelDescription.xml"), "{err}");
        // Another FMI version, or a Model Exchange only FMU, is named as such.
        let md = dir.path().join("modelDescription.xml");
        std::fs::write(
            &md,
            r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{x}"/>"#,
        )
        .unwrap();
        let err = Fmu::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("fmiVersion is 3.0; only FMI 2.0"), "{err}");
        std::fs::write(
            &md,
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{x}"><ModelExchange modelIdentifier="m"/></fmiModelDescription>"#,
        )
        .unwrap();
        let err = Fmu::load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("not a Co-Simulation FMU"), "{err}");
        assert!(matches!(
            Fmu::load(dir.path().join("missing.fmu")).unwrap_err(),
            LoadError::Io { .. }
        ));
    }
}
