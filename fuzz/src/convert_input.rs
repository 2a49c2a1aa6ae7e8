//! `mfp-cli convert` (`convert::run`, the binary's own path) on arbitrary bytes as the input
//! file. Byte 0 picks the format (`% 3`: ETH/UCY, NGSIM, Argoverse) and the `--dt`
//! (`/ 3 % 4`: the default, 1 s, 1e-12 s, 1e12 s); the rest is the file. Must end in `Ok` or a
//! one-line error naming a file or `--dt`, never a panic, and never leave a temporary file; an
//! `Ok` output must read back with one message per frame.

use mfp_cli::convert::{self, ConvertArgs, Format};
use mfp_cli::mcap_in::McapInput;

/// Scratch directory of this process (input and output files).
pub fn dir() -> std::path::PathBuf {
    crate::scratch::dir("convert")
}

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let Some((&sel, text)) = data.split_first() else {
        return;
    };
    let format = [Format::EthUcy, Format::Ngsim, Format::Argoverse][sel as usize % 3];
    let dt = [None, Some(1.0), Some(1e-12), Some(1e12)][(sel as usize / 3) % 4];
    let input = dir().join("in.txt");
    let out = dir().join("out.mcap");
    std::fs::write(&input, text).expect("write input");
    let _ = std::fs::remove_file(&out);
    let (i, o) = (input.display().to_string(), out.display().to_string());
    let args = ConvertArgs {
        format,
        input: &i,
        out: &o,
        dt,
        topic: "/agents",
    };
    match convert::run(&args) {
        Ok((frames, rows, agents)) => {
            assert!(frames >= 1 && frames <= rows && agents >= 1 && agents <= rows);
            let mut n = 0;
            for m in McapInput::open(&o).expect("the output opens") {
                let m = m.expect("the output reads back");
                let v: serde_json::Value =
                    serde_json::from_slice(&m.data).expect("the output holds JSON");
                assert!(v["agents"].as_array().is_some_and(|a| !a.is_empty()));
                n += 1;
            }
            assert_eq!(n, frames, "one message per frame");
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with(&i) || msg.starts_with(&o) || msg.starts_with("--dt"),
                "the error names no file: {msg}"
            );
            assert!(!out.exists(), "an output after an error");
        }
    }
    // Nothing half-written: the directory holds the input and at most the finished output.
    for e in std::fs::read_dir(dir()).expect("read dir").flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        assert!(
            name == "in.txt" || name == "out.mcap",
            "left behind: {name}"
        );
    }
}
