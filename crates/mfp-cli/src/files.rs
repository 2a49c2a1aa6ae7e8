//! Reading and writing the user's files: JSON documents (with errors that point at the bad
//! token), PNG images, and atomic writes (a temporary file beside the destination, renamed over
//! it), so that a failure never leaves a half-written output behind.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::fs::File;
use std::io::{BufReader, BufWriter, Write as _};
use std::path::Path;

use mfp_core::ContextImage;
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;

/// Read and parse a JSON file; the error names the file and the problem.
pub fn read_json(path: &str) -> CliResult<Value> {
    let text =
        std::fs::read_to_string(path).map_err(|e| CliError(format!("{path}: cannot read: {e}")))?;
    parse_json(path, &text)
}

/// Parse JSON text read from `path`; a NaN, Infinity or overflowing number gets a hint.
pub fn parse_json(path: &str, text: &str) -> CliResult<Value> {
    serde_json::from_str(text).map_err(|e| {
        let mut msg = format!("{path}: invalid JSON: {e}");
        let rest = text_at(text, e.line(), e.column());
        let rest = rest.trim_start_matches('-');
        if ["NaN", "Infinity", "inf", "nan"]
            .iter()
            .any(|t| rest.starts_with(t))
        {
            msg.push_str(" (NaN and Infinity are not JSON numbers; every value must be finite)");
        } else if e.to_string().starts_with("number out of range") {
            msg.push_str(" (the number overflows a 64-bit float; every value must be finite)");
        }
        CliError(msg)
    })
}

/// The text from 1-based (line, column) on; serde_json points at the last character read.
fn text_at(text: &str, line: usize, column: usize) -> &str {
    let Some(l) = text.lines().nth(line.saturating_sub(1)) else {
        return "";
    };
    let start = l
        .char_indices()
        .nth(column.saturating_sub(1))
        .map_or(l.len(), |(i, _)| i);
    // Back up over a partially read token (serde_json reports after its first character).
    let head = &l[..start];
    let back = head
        .char_indices()
        .rev()
        .take_while(|(_, c)| c.is_ascii_alphabetic() || *c == '-')
        .last()
        .map_or(start, |(i, _)| i);
    &l[back..]
}

/// Write `bytes` to a temporary file beside `path`, then rename it over `path`.
pub fn write_atomic(path: &str, bytes: &[u8]) -> CliResult<()> {
    let target = Path::new(path);
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    let base = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| CliError(format!("{path}: not a file name")))?;
    let tmp = dir.join(format!(".{base}.tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, target));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        fail!("{path}: cannot write: {e}");
    }
    Ok(())
}

/// Decode a PNG into 8-bit samples: (width, height, channels, data).
pub fn read_png(file: &str) -> CliResult<(usize, usize, usize, Vec<u8>)> {
    let f = File::open(file).map_err(|e| CliError(format!("{file}: cannot read: {e}")))?;
    let mut dec = png::Decoder::new(BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec
        .read_info()
        .map_err(|e| CliError(format!("{file}: not a readable PNG: {e}")))?;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| CliError(format!("{file}: not a readable PNG: {e}")))?;
    let ch = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => fail!("{file}: palette PNG was not expanded"),
    };
    buf.truncate(info.buffer_size());
    Ok((info.width as usize, info.height as usize, ch, buf))
}

/// An RGB (or RGBA, alpha ignored) PNG as a context image, values 0..255 as the reference feeds.
pub fn read_context_png(file: &str) -> CliResult<ContextImage> {
    let (w, h, ch, data) = read_png(file)?;
    if ch < 3 {
        fail!("{file}: context must be an RGB PNG (channels R, G, B), this one is greyscale");
    }
    let rgb: Vec<u8> = if ch == 3 {
        data
    } else {
        data.chunks_exact(4)
            .flat_map(|p| p.iter().take(3).copied())
            .collect()
    };
    ContextImage::from_rgb8(h, w, &rgb).map_err(|e| CliError(format!("{file}: {e}")))
}

/// Write interleaved 8-bit RGB as a PNG.
pub fn write_png_rgb(file: &str, width: usize, height: usize, rgb: &[u8]) -> CliResult<()> {
    let err = |e: &dyn std::fmt::Display| CliError(format!("{file}: cannot write: {e}"));
    let f = File::create(file).map_err(|e| err(&e))?;
    let mut enc = png::Encoder::new(BufWriter::new(f), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| err(&e))?;
    w.write_image_data(rgb).map_err(|e| err(&e))?;
    w.finish().map_err(|e| err(&e))
}

/// Write an RGB image as a PNG beside `out` under a temporary name, synced, then renamed into
/// place: a failure leaves nothing behind (and never a half-written `out`).
pub fn write_png_atomic(out: &str, (width, height): (u32, u32), rgb: &[u8]) -> CliResult<()> {
    let dest = Path::new(out);
    let tmp = crate::mcap_out::temp_beside(dest, "plot.png");
    let write = || -> Result<(), Box<dyn std::error::Error>> {
        let mut png_bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut png_bytes, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Flat colours with thin lines: adaptive filtering at full compression keeps a frame
        // around 100-200 kB instead of several times that.
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()?;
        let mut f = File::create(&tmp)?;
        f.write_all(&png_bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, dest)?;
        Ok(())
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CliError(format!("{out}: cannot write: {e}"))
    })
}
