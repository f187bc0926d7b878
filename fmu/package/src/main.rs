//! `cargo run -p fmu-package --release`: builds every FMU of the project into
//! `<target>/fmu/<Model>.fmu`, where `<target>` is `$CARGO_TARGET_DIR` or the
//! workspace's `target/`.
//!
//! For each model: `cargo build --release -p <crate>` (the cdylib), then a zip
//! with `modelDescription.xml` and `documentation/index.html` generated from the
//! model's variable table, and `binaries/linux64/<Model>.so`. Options:
//! `--debug` packages the debug build instead; `--out DIR` writes elsewhere.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use modeldesc::{html, xml, ModelDescription};

/// One FMU: the crate of its cdylib and its description.
struct Product {
    package: &'static str,
    description: fn() -> ModelDescription,
}

const PRODUCTS: &[Product] = &[
    Product {
        package: "fmu-adrc",
        description: fmu_models::controller::description,
    },
    Product {
        package: "fmu-plant",
        description: fmu_models::plant::description,
    },
];

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join("target"),
    }
}

fn build(packages: &[&str], release: bool) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.arg("build").arg("--locked").arg("-q");
    if release {
        cmd.arg("--release");
    }
    for p in packages {
        cmd.arg("-p").arg(p);
    }
    cmd.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let status = cmd.status().map_err(|e| format!("cannot run cargo: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("cargo build failed ({status})"))
    }
}

fn package(md: &ModelDescription, library: &Path, out: &Path) -> Result<PathBuf, String> {
    md.check().map_err(|e| format!("{}: {e}", md.model_name))?;
    let so = std::fs::read(library).map_err(|e| format!("{}: {e}", library.display()))?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let path = out.join(format!("{}.fmu", md.model_identifier));
    let tmp = out.join(format!(".{}.fmu.tmp", md.model_identifier));
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let entries: [(String, Vec<u8>); 3] = [
        ("modelDescription.xml".into(), xml::write(md).into_bytes()),
        (format!("binaries/linux64/{}.so", md.model_identifier), so),
        ("documentation/index.html".into(), html::write(md).into_bytes()),
    ];
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), options)
            .map_err(|e| e.to_string())?;
        zip.write_all(&bytes).map_err(|e| e.to_string())?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

fn main() -> ExitCode {
    let mut release = true;
    let mut out = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--debug" => release = false,
            "--out" => out = args.next().map(PathBuf::from),
            other => {
                eprintln!("fmu-package: unknown argument `{other}` (options: --debug, --out DIR)");
                return ExitCode::FAILURE;
            }
        }
    }
    let packages: Vec<&str> = PRODUCTS.iter().map(|p| p.package).collect();
    if let Err(e) = build(&packages, release) {
        eprintln!("fmu-package: {e}");
        return ExitCode::FAILURE;
    }
    let target = target_dir();
    let profile = if release { "release" } else { "debug" };
    let out = out.unwrap_or_else(|| target.join("fmu"));
    for p in PRODUCTS {
        let md = (p.description)();
        let library = target
            .join(profile)
            .join(format!("lib{}.so", md.model_identifier));
        match package(&md, &library, &out) {
            Ok(path) => println!("{}", path.display()),
            Err(e) => {
                eprintln!("fmu-package: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}
