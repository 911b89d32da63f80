//! Map files: ROS map_server `map.yaml` + PGM, and the ASCII form of DESIGN.md.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{GridMap, MapError, check_cell_size};

/// The map_server YAML keys (`mode` other than trinary is refused).
#[derive(Debug, Deserialize)]
struct MapYaml {
    image: Option<String>,
    resolution: Option<f64>,
    origin: Option<Vec<f64>>,
    #[serde(default = "default_occupied")]
    occupied_thresh: f64,
    #[serde(default = "default_free")]
    free_thresh: f64,
    #[serde(default)]
    negate: i64,
    #[serde(default)]
    mode: Option<String>,
}

fn default_occupied() -> f64 {
    0.65
}
fn default_free() -> f64 {
    0.196
}

/// The largest map file (YAML, ASCII or PGM image) read [bytes]: a 1000 × 1000 PGM is
/// 1 MB; `/dev/zero` or a gigabyte of garbage is refused after this much.
pub const MAX_MAP_FILE_BYTES: u64 = 64 << 20;

pub(crate) fn load(path: &Path) -> Result<GridMap, MapError> {
    // A missing file or a directory is that, whatever its name ends with.
    let io = |error| MapError::Io {
        path: path.to_path_buf(),
        error,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::other("is a directory, not a map file")));
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    match ext {
        "yaml" | "yml" => load_yaml(path),
        "txt" | "map" => load_ascii(path),
        _ => Err(MapError::Unsupported {
            path: path.to_path_buf(),
            reason: format!(
                "unknown map file extension `.{ext}` (use .yaml for map_server or .txt for ASCII)"
            ),
        }),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, MapError> {
    use std::io::Read;
    let io = |error| MapError::Io {
        path: path.to_path_buf(),
        error,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(MAX_MAP_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_MAP_FILE_BYTES {
        return Err(io(std::io::Error::other(format!(
            "larger than {MAX_MAP_FILE_BYTES} bytes: not a map"
        ))));
    }
    Ok(bytes)
}

/// ASCII map file: optional `cell_size_m: X` line (default 0.5), `#`/`.` rows top first;
/// blank lines and lines starting with `;` are ignored.
fn load_ascii(path: &Path) -> Result<GridMap, MapError> {
    let bytes = read(path)?;
    let text = String::from_utf8_lossy(&bytes);
    let mut cell_size_m = 0.5;
    let mut rows = Vec::new();
    for line in text.lines() {
        let line = line.trim_end();
        if line.trim().is_empty() || line.starts_with(';') {
            continue;
        }
        if let Some(v) = line.strip_prefix("cell_size_m:") {
            cell_size_m = v.trim().parse().map_err(|_| MapError::Invalid {
                source_name: path.display().to_string(),
                reason: format!("cell_size_m `{}` is not a number", v.trim()),
            })?;
            continue;
        }
        rows.push(line);
    }
    parse_ascii(&path.display().to_string(), &rows, cell_size_m)
}

pub(crate) fn parse_ascii(
    source_name: &str,
    rows: &[&str],
    cell_size_m: f64,
) -> Result<GridMap, MapError> {
    check_cell_size(source_name, cell_size_m)?;
    let Some(first) = rows.first() else {
        return Err(MapError::Invalid {
            source_name: source_name.into(),
            reason: "no rows".into(),
        });
    };
    let cols = first.chars().count();
    if cols == 0 {
        return Err(MapError::Invalid {
            source_name: source_name.into(),
            reason: "row 0 is empty".into(),
        });
    }
    let mut occupied = Vec::with_capacity(rows.len() * cols);
    for (row, text) in rows.iter().enumerate() {
        let found = text.chars().count();
        if found != cols {
            return Err(MapError::RaggedRows {
                source_name: source_name.into(),
                row,
                expected: cols,
                found,
            });
        }
        for (col, ch) in text.chars().enumerate() {
            occupied.push(match ch {
                '#' => true,
                '.' => false,
                _ => {
                    return Err(MapError::UnknownChar {
                        source_name: source_name.into(),
                        ch,
                        row,
                        col,
                    });
                }
            });
        }
    }
    Ok(GridMap::centred(rows.len(), cols, cell_size_m, occupied))
}

fn load_yaml(path: &Path) -> Result<GridMap, MapError> {
    let bytes = read(path)?;
    let y: MapYaml = serde_yaml_ng::from_slice(&bytes).map_err(|e| MapError::Yaml {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let p = || path.to_path_buf();
    let image = y.image.ok_or(MapError::MissingKey {
        path: p(),
        key: "image",
    })?;
    let resolution = y.resolution.ok_or(MapError::MissingKey {
        path: p(),
        key: "resolution",
    })?;
    let origin = y.origin.ok_or(MapError::MissingKey {
        path: p(),
        key: "origin",
    })?;
    if origin.len() != 3 {
        return Err(MapError::Yaml {
            path: p(),
            reason: format!("origin must be [x, y, yaw], got {} numbers", origin.len()),
        });
    }
    if origin[2] != 0.0 {
        return Err(MapError::Unsupported {
            path: p(),
            reason: format!("rotated map (origin yaw {} rad)", origin[2]),
        });
    }
    if let Some(mode) = y.mode.as_deref().filter(|m| *m != "trinary") {
        return Err(MapError::Unsupported {
            path: p(),
            reason: format!("mode `{mode}` (only trinary)"),
        });
    }
    for (name, v) in [
        ("occupied_thresh", y.occupied_thresh),
        ("free_thresh", y.free_thresh),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(MapError::BadThreshold {
                path: p(),
                reason: format!("{name} = {v} is outside [0, 1]"),
            });
        }
    }
    if y.free_thresh > y.occupied_thresh {
        return Err(MapError::BadThreshold {
            path: p(),
            reason: format!(
                "free_thresh {} > occupied_thresh {}",
                y.free_thresh, y.occupied_thresh
            ),
        });
    }
    if y.negate != 0 && y.negate != 1 {
        return Err(MapError::Yaml {
            path: p(),
            reason: format!("negate must be 0 or 1, got {}", y.negate),
        });
    }
    check_cell_size(&path.display().to_string(), resolution)?;
    let resolved: PathBuf = path
        .parent()
        .map_or_else(|| PathBuf::from(&image), |d| d.join(&image));
    if !resolved.is_file() {
        return Err(MapError::MissingImage {
            path: p(),
            image,
            resolved,
        });
    }
    let pgm = parse_pgm(&resolved, &read(&resolved)?)?;
    // map_server trinary: p = (max − v) / max (or v / max when negated); occupied if
    // p > occupied_thresh, free if p < free_thresh, unknown otherwise. Unknown cells are
    // treated as occupied: the robot must not plan through space nobody has seen.
    let occupied = pgm
        .pixels
        .iter()
        .map(|&v| {
            let v = f64::from(v) / f64::from(pgm.max_value);
            let p = if y.negate == 1 { v } else { 1.0 - v };
            p >= y.free_thresh
        })
        .collect();
    GridMap::with_origin(
        pgm.height,
        pgm.width,
        resolution,
        (origin[0], origin[1]),
        occupied,
    )
}

struct Pgm {
    width: usize,
    height: usize,
    max_value: u16,
    pixels: Vec<u16>,
}

/// Reads the next whitespace-separated header token, skipping `#` comments.
fn token<'a>(data: &'a [u8], pos: &mut usize) -> Option<&'a [u8]> {
    loop {
        while *pos < data.len() && data[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        if *pos < data.len() && data[*pos] == b'#' {
            while *pos < data.len() && data[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < data.len() && !data[*pos].is_ascii_whitespace() && data[*pos] != b'#' {
        *pos += 1;
    }
    (start < *pos).then(|| &data[start..*pos])
}

fn number(path: &Path, data: &[u8], pos: &mut usize, what: &str) -> Result<usize, MapError> {
    let t = token(data, pos).ok_or_else(|| MapError::BadPgmHeader {
        path: path.to_path_buf(),
        reason: format!("missing {what}"),
    })?;
    std::str::from_utf8(t)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| MapError::BadPgmHeader {
            path: path.to_path_buf(),
            reason: format!("{what} `{}` is not a number", String::from_utf8_lossy(t)),
        })
}

fn parse_pgm(path: &Path, data: &[u8]) -> Result<Pgm, MapError> {
    let bad = |reason: String| MapError::BadPgmHeader {
        path: path.to_path_buf(),
        reason,
    };
    let mut pos = 0;
    let magic = token(data, &mut pos).unwrap_or_default();
    let binary = match magic {
        b"P5" => true,
        b"P2" => false,
        _ => {
            return Err(bad(format!(
                "magic `{}` (expected P5 or P2)",
                String::from_utf8_lossy(magic)
            )));
        }
    };
    let width = number(path, data, &mut pos, "width")?;
    let height = number(path, data, &mut pos, "height")?;
    let max_value = number(path, data, &mut pos, "maxval")?;
    if width == 0 || height == 0 {
        return Err(bad(format!("empty image {width}×{height}")));
    }
    if max_value == 0 || max_value > 65535 {
        return Err(bad(format!("maxval {max_value} outside 1…65535")));
    }
    // Every pixel takes at least one byte of the file: a header that claims more is refused
    // before anything is allocated for it.
    let Some(expected) = width.checked_mul(height).filter(|&n| n <= data.len()) else {
        return Err(bad(format!(
            "image {width}×{height} has more pixels than the file has bytes ({})",
            data.len()
        )));
    };
    let mut pixels = Vec::with_capacity(expected);
    if binary {
        pos += 1; // exactly one whitespace byte ends the header
        let body = data.get(pos..).unwrap_or_default();
        let wide = max_value > 255;
        let bytes_per = if wide { 2 } else { 1 };
        let found = body.len() / bytes_per;
        if found < expected {
            return Err(MapError::TruncatedPixels {
                path: path.to_path_buf(),
                expected,
                found,
            });
        }
        for k in 0..expected {
            pixels.push(if wide {
                u16::from_be_bytes([body[2 * k], body[2 * k + 1]])
            } else {
                u16::from(body[k])
            });
        }
    } else {
        while pixels.len() < expected {
            let Some(t) = token(data, &mut pos) else {
                return Err(MapError::TruncatedPixels {
                    path: path.to_path_buf(),
                    expected,
                    found: pixels.len(),
                });
            };
            let v: usize = std::str::from_utf8(t)
                .ok()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| {
                    bad(format!(
                        "pixel `{}` is not a number",
                        String::from_utf8_lossy(t)
                    ))
                })?;
            pixels.push(v.min(max_value) as u16);
        }
    }
    for v in &mut pixels {
        *v = (*v).min(max_value as u16);
    }
    Ok(Pgm {
        width,
        height,
        max_value: max_value as u16,
        pixels,
    })
}
