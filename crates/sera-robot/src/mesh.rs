//! Triangle meshes from STL (binary and ASCII) and Wavefront OBJ files.
//!
//! Collision meshes are only vertices and triangles; normals, materials and texture
//! coordinates are ignored. The URDF `scale` is applied at load time so every later step
//! works in metres.

use std::path::Path;

use nalgebra::Point3;

use crate::error::{Result, RobotError};

/// A triangle mesh in its link's collision frame (after `scale`).
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions, metres.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Axis-aligned bounds `(min, max)` of the vertices, or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
        )
    }
}

/// Loads an STL or OBJ file (chosen by extension, case-insensitive) and scales it.
///
/// # Errors
/// [`RobotError::Io`] when the file cannot be read, [`RobotError::MeshParse`] for an unknown
/// extension, a malformed file or a mesh without triangles.
pub fn load_mesh(path: &Path, scale: [f64; 3]) -> Result<TriangleMesh> {
    let bytes = std::fs::read(path).map_err(|source| RobotError::Io {
        path: path.to_owned(),
        source,
    })?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let mut mesh = match ext.as_str() {
        "stl" => parse_stl(&bytes),
        "obj" => parse_obj(&bytes),
        other => Err(format!(
            "unsupported mesh format '.{other}' (sera reads .stl and .obj)"
        )),
    }
    .map_err(|message| RobotError::MeshParse {
        path: path.to_owned(),
        message,
    })?;
    let bad = |message: String| {
        Err(RobotError::MeshParse {
            path: path.to_owned(),
            message,
        })
    };
    if mesh.triangles.is_empty() {
        return bad("mesh has no triangles".into());
    }
    // A zero, negative-zero or huge scale, or a NaN vertex, would reach the collision
    // library as a degenerate or non-finite shape (which asserts): refuse it here, by name.
    if let Some(s) = scale
        .iter()
        .find(|s| !(s.is_finite() && **s != 0.0 && s.abs() <= 1e6))
    {
        return bad(format!(
            "scale {scale:?}: {s} is not a finite, non-zero factor of at most 1e6"
        ));
    }
    if let Some(i) = mesh
        .vertices
        .iter()
        .position(|v| !v.iter().all(|x| x.is_finite()))
    {
        return bad(format!(
            "vertex {i} ({:?}) is not finite",
            mesh.vertices[i].coords.as_slice()
        ));
    }
    for v in &mut mesh.vertices {
        v.x *= scale[0];
        v.y *= scale[1];
        v.z *= scale[2];
    }
    // Metres after scaling: a robot link is not a kilometre.
    if let Some(i) = mesh
        .vertices
        .iter()
        .position(|v| v.iter().any(|x| x.abs() > 1e3))
    {
        return bad(format!(
            "vertex {i} lies {:.3e} m from its frame after scale {scale:?}: not a robot link (wrong units?)",
            mesh.vertices[i].coords.amax()
        ));
    }
    Ok(mesh)
}

/// Parses binary or ASCII STL. Vertices are not welded (each facet adds three).
pub fn parse_stl(bytes: &[u8]) -> std::result::Result<TriangleMesh, String> {
    let is_binary = bytes.len() >= 84 && {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        84 + 50 * n == bytes.len()
    };
    if is_binary {
        let n = (bytes.len() - 84) / 50;
        let mut mesh = TriangleMesh {
            vertices: Vec::with_capacity(3 * n),
            triangles: Vec::with_capacity(n),
        };
        for i in 0..n {
            let rec = &bytes[84 + 50 * i..84 + 50 * (i + 1)];
            for k in 0..3 {
                let o = 12 + 12 * k;
                let f = |j: usize| {
                    f32::from_le_bytes([rec[o + j], rec[o + j + 1], rec[o + j + 2], rec[o + j + 3]])
                        as f64
                };
                mesh.vertices.push(Point3::new(f(0), f(4), f(8)));
            }
            let b = (3 * i) as u32;
            mesh.triangles.push([b, b + 1, b + 2]);
        }
        return Ok(mesh);
    }
    let text = std::str::from_utf8(bytes)
        .map_err(|_| "neither a binary STL (size does not match its facet count) nor ASCII text")?;
    if !text.trim_start().starts_with("solid") {
        return Err("not an STL file: binary size mismatch and no ASCII 'solid' header".into());
    }
    let mut mesh = TriangleMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    let mut pending = 0usize;
    for (lineno, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("vertex") => {
                let p = parse3(&mut it)
                    .ok_or_else(|| format!("line {}: bad vertex '{}'", lineno + 1, line.trim()))?;
                mesh.vertices.push(p);
                pending += 1;
            }
            Some("endloop") => {
                if pending != 3 {
                    return Err(format!(
                        "line {}: facet has {pending} vertices, expected 3",
                        lineno + 1
                    ));
                }
                let b = (mesh.vertices.len() - 3) as u32;
                mesh.triangles.push([b, b + 1, b + 2]);
                pending = 0;
            }
            _ => {}
        }
    }
    Ok(mesh)
}

fn parse3<'a>(it: &mut impl Iterator<Item = &'a str>) -> Option<Point3<f64>> {
    let x = it.next()?.parse().ok()?;
    let y = it.next()?.parse().ok()?;
    let z = it.next()?.parse().ok()?;
    Some(Point3::new(x, y, z))
}

/// Parses the `v` and `f` records of a Wavefront OBJ; polygons are fan-triangulated and
/// negative (relative) indices are supported.
pub fn parse_obj(bytes: &[u8]) -> std::result::Result<TriangleMesh, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "OBJ file is not UTF-8 text")?;
    let mut mesh = TriangleMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for (lineno, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let p = parse3(&mut it)
                    .ok_or_else(|| format!("line {}: bad vertex '{}'", lineno + 1, line.trim()))?;
                mesh.vertices.push(p);
            }
            Some("f") => {
                let n = mesh.vertices.len() as i64;
                let mut idx = Vec::with_capacity(4);
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| format!("line {}: bad face index '{tok}'", lineno + 1))?;
                    let i = if i < 0 { n + i } else { i - 1 };
                    if i < 0 || i >= n {
                        return Err(format!(
                            "line {}: face index {first} out of range (1..={n})",
                            lineno + 1
                        ));
                    }
                    idx.push(i as u32);
                }
                if idx.len() < 3 {
                    return Err(format!(
                        "line {}: face with fewer than 3 vertices",
                        lineno + 1
                    ));
                }
                for k in 1..idx.len() - 1 {
                    mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_stl_and_obj_give_the_same_triangle() {
        let stl = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = parse_stl(stl).unwrap();
        assert_eq!(m.triangles.len(), 1);
        let obj = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(m.vertices, obj.vertices);
        let neg = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf -4/1 -3/2 -1/3 -2\n").unwrap();
        assert_eq!(neg.triangles, vec![[0, 1, 3], [0, 3, 2]]);
    }

    #[test]
    fn binary_stl_round_trip() {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&[0u8; 12]);
        for v in [[0f32, 0., 0.], [2., 0., 0.], [0., 3., 0.]] {
            for c in v {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
        let m = parse_stl(&b).unwrap();
        assert_eq!(m.vertices[2], Point3::new(0.0, 3.0, 0.0));
        assert!(parse_stl(&b[..b.len() - 1]).is_err());
        assert!(parse_obj(b"v 0 0 0\nf 1 2 3\n").is_err());
    }
}
