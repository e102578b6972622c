//! CLI contract of `egoactor sample-indices`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::process::Command;

fn indices(n: &str) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(["sample-indices", "--frames", n])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn prints_history_and_recent_indices() {
    assert_eq!(indices("0"), "{\"history\":[],\"recent\":[]}\n");
    assert_eq!(indices("1"), "{\"history\":[],\"recent\":[0]}\n");
    assert_eq!(indices("4"), "{\"history\":[0],\"recent\":[1,2,3]}\n");
    assert_eq!(
        indices("14"),
        "{\"history\":[0,1,2,3,4,6,7,8,9,10],\"recent\":[11,12,13]}\n"
    );
    assert_eq!(
        indices("100"),
        "{\"history\":[0,11,21,32,43,53,64,75,85,96],\"recent\":[97,98,99]}\n"
    );
}

#[test]
fn rejects_a_negative_count() {
    let o = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(["sample-indices", "--frames", "-3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2)); // clap's usage error
}
