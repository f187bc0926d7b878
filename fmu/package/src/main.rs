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
//! 3. the same for Windows, `binaries/win64/<Model>.dll`, built by
//!    `scripts/cargo-win64` (Debian's rustc 1.96 and mingw-w64, for the target
//!    `x86_64-win7-windows-gnu`: Windows 7 and later, and Wine; README, "The FMUs on
//!    Windows"), its debug info in `<target>/fmu/<Model>.dll.debug`;
//! 4. a zip with `modelDescription.xml` and `documentation/index.html` generated
//!    from the model's variable table, `binaries/linux64/<Model>.so` and
//!    `binaries/win64/<Model>.dll`.
//!
//! `--platform linux64` (or `win64`) packages one platform only.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{bail, Context, Result};
use clap::Parser;
use modeldesc::{html, xml, ModelDescription};

mod ssp;

/// The target of the packaged binaries: x86-64 Linux, glibc 2.17.
const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu.2.17";
/// The directory cargo builds [`PORTABLE_TARGET`] into (zigbuild drops the
/// glibc version from the triple).
const PORTABLE_TARGET_DIR: &str = "x86_64-unknown-linux-gnu";

/// The Windows target of the win64 DLLs (scripts/cargo-win64 builds for it).
const WIN64_TARGET: &str = "x86_64-win7-windows-gnu";

/// A platform folder of `binaries/` (FMI 2.0, section 2.1.8) that the FMUs carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum)]
enum Platform {
    /// x86-64 Linux, glibc 2.17 or later: `binaries/linux64/<Model>.so`.
    Linux64,
    /// x86-64 Windows 7 or later: `binaries/win64/<Model>.dll`.
    Win64,
}

impl Platform {
    /// The folder under `binaries/`.
    fn folder(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
        }
    }

    /// The library's file name as cargo builds it, and as the FMU carries it.
    fn file_names(self, model_identifier: &str) -> (String, String) {
        match self {
            Platform::Linux64 => (
                format!("lib{model_identifier}.so"),
                format!("{model_identifier}.so"),
            ),
            Platform::Win64 => (
                format!("{model_identifier}.dll"),
                format!("{model_identifier}.dll"),
            ),
        }
    }

    /// The objcopy that reads this platform's object format.
    fn objcopy(self) -> &'static str {
        match self {
            Platform::Linux64 => "objcopy",
            Platform::Win64 => "x86_64-w64-mingw32-objcopy",
        }
    }

    /// The file of the split debug info, beside the .fmu.
    fn debug_file(self, model_identifier: &str) -> String {
        match self {
            Platform::Linux64 => format!("{model_identifier}.debug"),
            Platform::Win64 => format!("{model_identifier}.dll.debug"),
        }
    }
}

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
    Product {
        package: "fmu-pushes",
        description: fmu_models::pushes::description,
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
    /// The platforms to build and package (repeat the flag, or give a list); default
    /// both. win64 needs the toolchain `bash scripts/setup.sh` installs.
    #[arg(long = "platform", value_enum, value_delimiter = ',', default_values_t = [Platform::Linux64, Platform::Win64])]
    platforms: Vec<Platform>,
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

/// Builds the linux64 cdylibs; returns the directory they are in.
fn build_linux64(packages: &[&str], args: &Args) -> Result<PathBuf> {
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

/// Builds the win64 DLLs with `scripts/cargo-win64`; returns the directory they
/// are in.
fn build_win64(packages: &[&str], args: &Args) -> Result<PathBuf> {
    let script = workspace().join("scripts/cargo-win64");
    let mut cmd = Command::new("bash");
    cmd.arg(&script).args(["build", "--locked", "-q"]);
    if !args.debug {
        cmd.arg("--release");
    }
    for p in packages {
        cmd.arg("-p").arg(p);
    }
    // The host cargo's variables would point the Debian toolchain at rustup's.
    for var in ["CARGO", "RUSTC", "RUSTDOC", "RUSTUP_TOOLCHAIN", "RUSTC_WRAPPER"] {
        cmd.env_remove(var);
    }
    cmd.current_dir(workspace());
    let status = cmd
        .status()
        .with_context(|| format!("cannot run {}", script.display()))?;
    if !status.success() {
        bail!(
            "the win64 build failed ({status}); `bash scripts/setup.sh` installs its toolchain, \
             or package with --platform linux64"
        );
    }
    let profile = if args.debug { "debug" } else { "release" };
    Ok(target_dir().join("win64").join(WIN64_TARGET).join(profile))
}

/// Runs `tool` (an objcopy) with `args`.
fn objcopy(tool: &str, args: &[&std::ffi::OsStr]) -> Result<()> {
    let status = Command::new(tool)
        .args(args)
        .status()
        .with_context(|| format!("cannot run {tool} (binutils)"))?;
    if !status.success() {
        bail!("{tool} {args:?} failed ({status})");
    }
    Ok(())
}

/// Splits the debug info of `library` into `debug`, and returns the stripped
/// library (with a `.gnu_debuglink` to `debug`).
fn strip(platform: Platform, library: &Path, debug: &Path) -> Result<Vec<u8>> {
    let objcopy = |args: &[&std::ffi::OsStr]| objcopy(platform.objcopy(), args);
    objcopy(&[
        "--only-keep-debug".as_ref(),
        library.as_os_str(),
        debug.as_os_str(),
    ])?;
    let stripped = debug.with_extension("stripped");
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

/// Zips the FMU of `md` with the libraries built for each platform (in the
/// directories `built`) into `out`.
fn package(md: &ModelDescription, built: &[(Platform, PathBuf)], out: &Path) -> Result<PathBuf> {
    md.check().with_context(|| md.model_name)?;
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    let mut entries: Vec<(String, Vec<u8>)> =
        vec![("modelDescription.xml".into(), xml::write(md).into_bytes())];
    for (platform, dir) in built {
        let (built_name, fmu_name) = platform.file_names(md.model_identifier);
        let debug = out.join(platform.debug_file(md.model_identifier));
        let library = strip(*platform, &dir.join(built_name), &debug)?;
        entries.push((format!("binaries/{}/{fmu_name}", platform.folder()), library));
    }
    entries.push(("documentation/index.html".into(), html::write(md).into_bytes()));
    let path = out.join(format!("{}.fmu", md.model_identifier));
    let tmp = out.join(format!(".{}.fmu.tmp", md.model_identifier));
    let file = std::fs::File::create(&tmp).with_context(|| tmp.display().to_string())?;
    let mut zip = zip::ZipWriter::new(file);
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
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
    let mut platforms = args.platforms.clone();
    platforms.sort();
    platforms.dedup();
    let built = platforms
        .iter()
        .map(|&platform| {
            let dir = match platform {
                Platform::Linux64 => build_linux64(&packages, args)?,
                Platform::Win64 => build_win64(&packages, args)?,
            };
            Ok((platform, dir))
        })
        .collect::<Result<Vec<_>>>()?;
    let out = args.out.clone().unwrap_or_else(|| target_dir().join("fmu"));
    for p in PRODUCTS {
        let md = (p.description)();
        println!("{}", package(&md, &built, &out)?.display());
    }
    println!("{}", ssp::write(&out)?.display());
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
