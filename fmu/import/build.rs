// The master's logger must be a C variadic function (fmi2CallbackLogger); stable
// Rust cannot define one, so a few lines of C format the message and hand it on.
fn main() {
    println!("cargo:rerun-if-changed=src/logger.c");
    cc::Build::new().file("src/logger.c").compile("fmi_host_logger");
}
