//! Builds JSBSim 1.3.3 from its source distribution and links it with the shim.
//!
//! - Source: `JSBSIM_SRC` (an unpacked JSBSim source tree) when set; otherwise the
//!   pinned source distribution, fetched with `pip download` (hash-pinned) and
//!   checked again here against its sha256.
//! - Cache: the unpacked source and the compiled static libraries live outside the
//!   target directory, in `JSBSIM_CACHE_DIR` or `$XDG_CACHE_HOME/motioncue` or
//!   `$HOME/.cache/motioncue`, under `jsbsim-<version>-<hash prefix>`, so a fresh
//!   clone reuses them. With `JSBSIM_SRC` the build goes to `OUT_DIR` instead.
//! - JSBSim is compiled at -O2 whatever the profile, so the cache is one build.
//! - The shim (`shim/jsbsim_shim.cpp`) is compiled every time; it is small.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

const VERSION: &str = "1.3.3";
const SHA256: &str = "7b2b1f5dc3728f9c5fd98dc95da23c0b12fc31306142373f6d612ebf1a49f899";

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=shim/jsbsim_shim.cpp");
    println!("cargo:rerun-if-env-changed=JSBSIM_SRC");
    println!("cargo:rerun-if-env-changed=JSBSIM_CACHE_DIR");
    if let Err(error) = build() {
        panic!("building JSBSim failed: {error}");
    }
}

fn build() -> Result<(), String> {
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    let (source, lib_dir) = match std::env::var_os("JSBSIM_SRC") {
        Some(source) => {
            let source = PathBuf::from(source);
            let lib_dir = out_dir.join("jsbsim-lib");
            compile_jsbsim(&source, &lib_dir)?;
            (source, lib_dir)
        }
        None => cached_build()?,
    };
    let include = source.join("src");
    cc::Build::new()
        .cpp(true)
        .std("c++17")
        .file("shim/jsbsim_shim.cpp")
        .include(&include)
        .define("JSBSIM_VERSION", Some(&*format!("\"{VERSION}\"")))
        .warnings(false)
        .compile("jsbsim_shim");
    println!("cargo:rustc-link-search=native={}", lib_dir.display());
    println!("cargo:rustc-link-lib=static=jsbsim");
    println!("cargo:rustc-link-lib=static=jsbsim_c");
    println!("cargo:rustc-link-lib=dylib=stdc++");
    println!("cargo:rustc-env=JSBSIM_DATA_ROOT={}", source.display());
    let executable = standalone_program(&source, &lib_dir)?;
    println!("cargo:rustc-env=JSBSIM_EXECUTABLE={}", executable.display());
    Ok(())
}

/// JSBSim's own command-line program (`src/JSBSim.cpp`) linked against the built
/// libraries, next to them: a real external simulator for the UDP tests.
fn standalone_program(source: &Path, lib_dir: &Path) -> Result<PathBuf, String> {
    let executable = lib_dir.join("JSBSim");
    if executable.exists() {
        return Ok(executable);
    }
    let src = source.join("src");
    let staging = lib_dir.join(format!("JSBSim-linking-{}", std::process::id()));
    let compiler = cc::Build::new()
        .cpp(true)
        .std("c++17")
        .opt_level(2)
        .debug(false)
        .cargo_metadata(false)
        .try_get_compiler()
        .map_err(|e| e.to_string())?;
    let status = compiler
        .to_command()
        .arg(src.join("JSBSim.cpp"))
        .arg("-I")
        .arg(&src)
        .arg("-I")
        .arg(src.join("simgear/xml"))
        .arg(format!("-DJSBSIM_VERSION=\"{VERSION}\""))
        .arg("-DXML_STATIC")
        .arg("-o")
        .arg(&staging)
        .arg("-L")
        .arg(lib_dir)
        .args(["-ljsbsim", "-ljsbsim_c", "-lpthread"])
        .status()
        .map_err(|e| format!("cannot run the C++ compiler: {e}"))?;
    if !status.success() {
        return Err(format!("linking the JSBSim program failed ({status})"));
    }
    if std::fs::rename(&staging, &executable).is_err() {
        let _ = std::fs::remove_file(&staging);
    }
    Ok(executable)
}

/// The cached source and libraries, fetching and compiling them if absent.
fn cached_build() -> Result<(PathBuf, PathBuf), String> {
    let root = cache_root()?;
    let entry = root.join(format!("jsbsim-{VERSION}-{}", &SHA256[..16]));
    let source = entry.join(format!("jsbsim-{VERSION}"));
    let lib_dir = entry.join("lib");
    if lib_dir.join("complete").exists() && source.join("src").exists() {
        return Ok((source, lib_dir));
    }
    std::fs::create_dir_all(&entry)
        .map_err(|e| format!("cannot create {}: {e}", entry.display()))?;
    if !source.join("src").exists() {
        let archive = fetch(&entry)?;
        unpack(&archive, &entry)?;
    }
    // Build into a private directory, then move it into place, so two builds at
    // once cannot see a half-written cache.
    let staging = entry.join(format!("lib-building-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    compile_jsbsim(&source, &staging)?;
    std::fs::write(staging.join("complete"), VERSION).map_err(|e| e.to_string())?;
    if std::fs::rename(&staging, &lib_dir).is_err() {
        // Another build finished first; use its result.
        let _ = std::fs::remove_dir_all(&staging);
    }
    Ok((source, lib_dir))
}

fn cache_root() -> Result<PathBuf, String> {
    if let Some(dir) = std::env::var_os("JSBSIM_CACHE_DIR") {
        return Ok(PathBuf::from(dir));
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return Ok(PathBuf::from(dir).join("motioncue"));
    }
    match std::env::var_os("HOME") {
        Some(home) => Ok(PathBuf::from(home).join(".cache").join("motioncue")),
        None => Err("no JSBSIM_CACHE_DIR, XDG_CACHE_HOME or HOME to cache JSBSim in".into()),
    }
}

/// Downloads the pinned source distribution with pip and checks its hash.
fn fetch(entry: &Path) -> Result<PathBuf, String> {
    let archive = entry.join(format!("jsbsim-{VERSION}.tar.gz"));
    if !archive.exists() || sha256_of(&archive)? != SHA256 {
        let requirements = entry.join("requirements.txt");
        std::fs::write(
            &requirements,
            format!("jsbsim=={VERSION} --hash=sha256:{SHA256}\n"),
        )
        .map_err(|e| e.to_string())?;
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let status = Command::new(&python)
            .args([
                "-m",
                "pip",
                "download",
                "--no-deps",
                "--no-binary",
                "jsbsim",
                "--require-hashes",
                "-r",
            ])
            .arg(&requirements)
            .arg("-d")
            .arg(entry)
            .status()
            .map_err(|e| format!("cannot run `{python} -m pip download`: {e}"))?;
        if !status.success() {
            return Err(format!(
                "`{python} -m pip download jsbsim=={VERSION}` failed ({status})"
            ));
        }
    }
    let digest = sha256_of(&archive)?;
    if digest != SHA256 {
        return Err(format!(
            "{} has sha256 {digest}, expected {SHA256}",
            archive.display()
        ));
    }
    Ok(archive)
}

fn sha256_of(path: &Path) -> Result<String, String> {
    use sha2::Digest;
    let mut file =
        std::fs::File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    let mut hasher = sha2::Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let read = file.read(&mut buffer).map_err(|e| e.to_string())?;
        if read == 0 {
            break;
        }
        hasher.update(&buffer[..read]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect())
}

fn unpack(archive: &Path, entry: &Path) -> Result<(), String> {
    let staging = entry.join(format!("unpacking-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    let file = std::fs::File::open(archive).map_err(|e| e.to_string())?;
    tar::Archive::new(flate2::read::GzDecoder::new(file))
        .unpack(&staging)
        .map_err(|e| format!("cannot unpack {}: {e}", archive.display()))?;
    let unpacked = staging.join(format!("jsbsim-{VERSION}"));
    let target = entry.join(format!("jsbsim-{VERSION}"));
    if std::fs::rename(&unpacked, &target).is_err() && !target.join("src").exists() {
        return Err(format!(
            "cannot move the unpacked source to {}",
            target.display()
        ));
    }
    let _ = std::fs::remove_dir_all(&staging);
    Ok(())
}

/// Compiles JSBSim's C++ into `libjsbsim.a` and its C (the bundled expat and the
/// MSIS atmosphere) into `libjsbsim_c.a`, in `lib_dir`.
fn compile_jsbsim(source: &Path, lib_dir: &Path) -> Result<(), String> {
    let src = source.join("src");
    if !src.join("FGFDMExec.cpp").exists() {
        return Err(format!(
            "{} is not a JSBSim source tree (no src/FGFDMExec.cpp)",
            source.display()
        ));
    }
    std::fs::create_dir_all(lib_dir).map_err(|e| e.to_string())?;
    // Programs, a test, the files that other C files #include, and trim sources
    // that JSBSim's own CMake lists leave out.
    let skipped = [
        "JSBSim.cpp",
        "JSBSim.minimal.cpp",
        "nrlmsise-00_test.c",
        "xmltok_impl.c",
        "xmltok_ns.c",
        "FGSimplexTrim.cpp",
        "FGTrimAnalysis.cpp",
        "FGTrimAnalysisControl.cpp",
        "FGTrimmer.cpp",
        "FGNelderMead.cpp",
    ];
    let mut cpp_files = Vec::new();
    let mut c_files = Vec::new();
    collect_sources(&src, &skipped, &mut cpp_files, &mut c_files)?;
    cpp_files.sort();
    c_files.sort();
    cached_library(lib_dir)
        .files(&c_files)
        .include(src.join("simgear/xml"))
        .include(src.join("models/atmosphere/MSIS"))
        .define("HAVE_EXPAT_CONFIG_H", None)
        .compile("jsbsim_c");
    cached_library(lib_dir)
        .cpp(true)
        .std("c++17")
        .files(&cpp_files)
        .include(&src)
        .include(src.join("simgear/xml"))
        .define("JSBSIM_VERSION", Some(&*format!("\"{VERSION}\"")))
        .compile("jsbsim");
    Ok(())
}

/// A build into `lib_dir` at -O2 without debug info, whatever the Cargo profile, so
/// the cache holds one build; linking is declared by `build()`.
fn cached_library(lib_dir: &Path) -> cc::Build {
    let mut build = cc::Build::new();
    build
        .define("XML_STATIC", None)
        .opt_level(2)
        .debug(false)
        .warnings(false)
        .out_dir(lib_dir)
        .cargo_metadata(false);
    build
}

fn collect_sources(
    dir: &Path,
    skipped: &[&str],
    cpp_files: &mut Vec<PathBuf>,
    c_files: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    for entry in entries {
        let path = entry.map_err(|e| e.to_string())?.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        if path.is_dir() {
            // The Python module is not part of the C++ library.
            if name != "python" {
                collect_sources(&path, skipped, cpp_files, c_files)?;
            }
        } else if skipped.contains(&name.as_str()) {
            continue;
        } else if name.ends_with(".cpp") || name.ends_with(".cxx") {
            cpp_files.push(path);
        } else if name.ends_with(".c") {
            c_files.push(path);
        }
    }
    Ok(())
}
