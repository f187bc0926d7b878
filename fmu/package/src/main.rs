//! `cargo run -p fmu-package --release`: builds every FMU of the project into
//! `<target>/fmu/<Model>.fmu`, where `<target>` is `$CARGO_TARGET_DIR` or the
//! workspace's `target/`.
//!
//! For each model:
//! 1. the cdylib, built for glibc 2.17 (manylinux2014, the floor of FMPy's and
//!    most Python wheels: RHEL 7 and later, Ubuntu 14.04 and later) with
//!    `cargo zigbuild --target x86_64-unknown-linux-gnu.2.17`, so that the FMU
//!    loads on the older Linux machines FMI tools run on; `--native` builds with
//!    the host toolchain instead (the .so then needs this machine's glibc);
//! 2. its debug info split off into `<target>/fmu/<Model>.debug` (objcopy
//!    `--only-keep-debug`), and the library stripped, with a `.gnu_debuglink` to
//!    that file (gdb finds it when it sits beside the unpacked library or in a
//!    debug directory);
//! 3. a zip with `modelDescription.xml` and `documentation/index.html` generated
//!    from the model's variable table, and `binaries/linux64/<Model>.so`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{bail, Context, Result};
use clap::Parser;
use modeldesc::{html, xml, ModelDescription};

/// The target of the packaged binaries: x86-64 Linux, glibc 2.17.
const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu.2.17";
/// The directory cargo builds [`PORTABLE_TARGET`] into (zigbuild drops the
/// glibc version from the triple).
const PORTABLE_TARGET_DIR: &str = "x86_64-unknown-linux-gnu";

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

/// Builds target/fmu/PendubotADRC.fmu and target/fmu/PendubotPlant.fmu.
#[derive(Debug, Parser)]
#[command(name = "fmu-package")]
struct Args {
    /// Package the debug build instead of the release build.
    #[arg(long)]
    debug: bool,
    /// Build with the host toolchain instead of for glibc 2.17 with cargo-zigbuild
    /// (the FMU then needs this machine's glibc or newer).
    #[arg(long)]
    native: bool,
    /// Directory for the .fmu and .debug files (default `<target>/fmu`).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn workspace() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    root.canonicalize().unwrap_or(root)
}

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => workspace().join("target"),
    }
}

/// The clang include flags bindgen (fmi-sys' build script) needs under
/// cargo-zigbuild: zigbuild points clang at zig's sysroot, whose libc headers are
/// not meant to be included directly, so `stddef.h` and `stdlib.h` are not found.
/// The FMI headers only need those types, which are the same on every x86-64
/// Linux, so the host's clang builtin and libc headers serve.
fn bindgen_includes() -> String {
    let builtin = std::fs::read_dir("/usr/lib")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
        .flat_map(|llvm| {
            std::fs::read_dir(llvm.path().join("lib/clang"))
                .into_iter()
                .flatten()
                .flatten()
        })
        .map(|version| version.path().join("include"))
        .filter(|include| include.join("stddef.h").exists())
        .max();
    let mut flags: Vec<String> = builtin
        .map(|p| format!("-I{}", p.display()))
        .into_iter()
        .collect();
    flags.extend(["-I/usr/include/x86_64-linux-gnu".into(), "-I/usr/include".into()]);
    flags.join(" ")
}

/// Builds the cdylibs; returns the directory they are in.
fn build(packages: &[&str], args: &Args) -> Result<PathBuf> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    if args.native {
        cmd.arg("build");
    } else {
        let zigbuild = Command::new("cargo-zigbuild").arg("--version").output();
        if !zigbuild.is_ok_and(|o| o.status.success()) {
            bail!(
                "cargo-zigbuild is not installed: `bash scripts/setup.sh` installs it and zig, or \
                 package with --native (the FMU then needs this machine's glibc)"
            );
        }
        cmd.args(["zigbuild", "--target", PORTABLE_TARGET]);
        cmd.env("BINDGEN_EXTRA_CLANG_ARGS", bindgen_includes());
        // zig comes from PyPI's ziglang, in the virtual environment of the set-up;
        // cargo-zigbuild runs it as `python3 -m ziglang`.
        let venv = workspace().join(".venv/bin");
        if venv.join("python3").exists() {
            let path = std::env::var_os("PATH").unwrap_or_default();
            let joined = std::env::join_paths(std::iter::once(venv).chain(std::env::split_paths(&path)))
                .context("PATH")?;
            cmd.env("PATH", joined);
        }
    }
    cmd.args(["--locked", "-q"]);
    if !args.debug {
        cmd.arg("--release");
    }
    for p in packages {
        cmd.arg("-p").arg(p);
    }
    cmd.current_dir(workspace());
    let status = cmd.status().context("cannot run cargo")?;
    if !status.success() {
        bail!("cargo build failed ({status})");
    }
    let profile = if args.debug { "debug" } else { "release" };
    let target = target_dir();
    Ok(if args.native {
        target.join(profile)
    } else {
        target.join(PORTABLE_TARGET_DIR).join(profile)
    })
}

/// Runs `objcopy` with `args`.
fn objcopy(args: &[&std::ffi::OsStr]) -> Result<()> {
    let status = Command::new("objcopy")
        .args(args)
        .status()
        .context("cannot run objcopy (binutils)")?;
    if !status.success() {
        bail!("objcopy {args:?} failed ({status})");
    }
    Ok(())
}

/// Splits the debug info of `library` into `debug`, and returns the stripped
/// library (with a `.gnu_debuglink` to `debug`).
fn strip(library: &Path, debug: &Path) -> Result<Vec<u8>> {
    objcopy(&[
        "--only-keep-debug".as_ref(),
        library.as_os_str(),
        debug.as_os_str(),
    ])?;
    let stripped = debug.with_extension("so.stripped");
    let link = format!("--add-gnu-debuglink={}", debug.display());
    objcopy(&[
        "--strip-all".as_ref(),
        link.as_ref(),
        library.as_os_str(),
        stripped.as_os_str(),
    ])?;
    let bytes = std::fs::read(&stripped).with_context(|| stripped.display().to_string())?;
    std::fs::remove_file(&stripped).with_context(|| stripped.display().to_string())?;
    Ok(bytes)
}

fn package(md: &ModelDescription, library: &Path, out: &Path) -> Result<PathBuf> {
    md.check().with_context(|| md.model_name)?;
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    let debug = out.join(format!("{}.debug", md.model_identifier));
    let so = strip(library, &debug)?;
    let path = out.join(format!("{}.fmu", md.model_identifier));
    let tmp = out.join(format!(".{}.fmu.tmp", md.model_identifier));
    let file = std::fs::File::create(&tmp).with_context(|| tmp.display().to_string())?;
    let mut zip = zip::ZipWriter::new(file);
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let entries: [(String, Vec<u8>); 3] = [
        ("modelDescription.xml".into(), xml::write(md).into_bytes()),
        (format!("binaries/linux64/{}.so", md.model_identifier), so),
        ("documentation/index.html".into(), html::write(md).into_bytes()),
    ];
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), options)?;
        zip.write_all(&bytes)?;
    }
    zip.finish()?;
    std::fs::rename(&tmp, &path).with_context(|| path.display().to_string())?;
    Ok(path)
}

fn run(args: &Args) -> Result<()> {
    let packages: Vec<&str> = PRODUCTS.iter().map(|p| p.package).collect();
    let built = build(&packages, args)?;
    let out = args.out.clone().unwrap_or_else(|| target_dir().join("fmu"));
    for p in PRODUCTS {
        let md = (p.description)();
        let library = built.join(format!("lib{}.so", md.model_identifier));
        println!("{}", package(&md, &library, &out)?.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu-package: {e:#}");
            ExitCode::FAILURE
        }
    }
}
