//! Links the system `OpenBLAS` when the `openblas` feature is on (nothing otherwise).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "openblas")]
    if let Err(e) = pkg_config::Config::new()
        .atleast_version("0.3")
        .probe("openblas")
    {
        // pkg-config prints the search; say what to install.
        panic!(
            "the `openblas` feature links the system OpenBLAS, which pkg-config did not \
             find ({e}); install it (Debian/Ubuntu: apt install libopenblas-dev) or build \
             without the feature"
        );
    }
}
