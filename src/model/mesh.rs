//! Mesh files as bounding spheres: the vertices of an STL, Wavefront OBJ or COLLADA (`.dae`)
//! file ([`mesh_vertices`]), their bounding sphere ([`bounding_sphere`]), and where a URDF's
//! `package://` file names are looked for ([`resolve_mesh`]).
//!
//! # Bounding sphere
//!
//! Ritter's algorithm (J. Ritter, "An efficient bounding sphere", Graphics Gems, 1990): from a
//! vertex x, take the vertex y farthest from x and the vertex z farthest from y; start with the
//! sphere on the diameter yz; then, for each vertex p outside the sphere (distance d > r), grow
//! it to the smallest sphere holding the old one and p: `r' = (r + d)/2`, the centre moved
//! `d − r'` towards p. Finally r is set to `max_k |v_k − c|` (recomputed, so no rounding of the
//! growth steps can leave a vertex outside) and widened by a relative 1e-12 (1 pm on a 1 m
//! sphere) so that the rigid transforms applied afterwards keep every vertex inside.
//!
//! **Guarantee:** every vertex is inside the sphere (`|v − c| ≤ r`). The sphere is not the
//! minimal one: Ritter's is typically 5–20% larger. The minimal radius r* lies in
//! `[D/2, D·√(3/8)]` (D: the largest distance between two vertices; the upper bound is Jung's
//! theorem), so `r / (D/2)` bounds how far from minimal it is; for a cube, a box or a sphere
//! sampled symmetrically Ritter's is exact (y and z are opposite corners).
//!
//! # Formats
//!
//! - **STL** (binary or ASCII) with [`stl_io`]; vertices are `f32` in the file.
//! - **OBJ** with [`tobj`]: the `v` positions of every object (materials are not read).
//! - **COLLADA** with `roxmltree`: the `<float_array>` of each `<geometry>`'s `POSITION` source
//!   (the positions its primitives' `<p>` index, or all of them when it has no primitive),
//!   placed by the `<node>` transforms of the scene
//!   (`<matrix>`, `<translate>`, `<rotate>`, `<scale>`, composed in document order, and
//!   `<instance_node>`), and scaled by `<asset><unit meter>`. `<up_axis>` is not applied (as
//!   Pinocchio's mesh loader reads these files: the robot's axes are the file's). A document
//!   without a `<visual_scene>` gives every geometry's positions untransformed.
//!
//! # Where files are found
//!
//! A file name in a URDF is `package://NAME/REST`, `file:///absolute/path`, an absolute path,
//! or a path relative to the URDF's folder (to the working directory for a URDF given as a
//! string). `package://NAME/REST` is looked for, in this order, as:
//! 1. `DIR/NAME/REST`, or `DIR/REST` when DIR itself is named NAME, for each DIR of the
//!    overlay's `package_dirs`;
//! 2. the same for each folder of the `ROS_PACKAGE_PATH` environment variable (ROS 1);
//! 3. `PREFIX/share/NAME/REST` for each folder of `AMENT_PREFIX_PATH` (ROS 2);
//! 4. `A/REST` for each folder A above the URDF (nearest first) that is named NAME: a URDF
//!    inside its own package finds its meshes with no configuration (e.g. the URDFs of
//!    `example-robot-data`, whose package folder is `share/example-robot-data`).

use nalgebra::{Matrix4, Vector3, Vector4};
use roxmltree::{Document, Node};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Relative widening of the final radius (see the module docs).
const SLACK: f64 = 1e-12;

/// Ritter's bounding sphere of `points` (see the module docs): `(centre, radius)` with every
/// point inside, or `None` for no points or a point that is not finite.
pub fn bounding_sphere(points: &[[f64; 3]]) -> Option<([f64; 3], f64)> {
    let p: Vec<Vector3<f64>> = points.iter().map(|v| Vector3::from(*v)).collect();
    let first = *p.first()?;
    if p.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
        return None;
    }
    let farthest = |from: &Vector3<f64>| {
        p.iter()
            .copied()
            .max_by(|a, b| {
                (a - from)
                    .norm_squared()
                    .total_cmp(&(b - from).norm_squared())
            })
            .unwrap_or(*from)
    };
    let y = farthest(&first);
    let z = farthest(&y);
    let mut c = (y + z) / 2.0;
    let mut r = (z - y).norm() / 2.0;
    for v in &p {
        let d = (v - c).norm();
        if d > r {
            let grown = (r + d) / 2.0;
            c += (v - c) * ((d - grown) / d);
            r = grown;
        }
    }
    let r = p.iter().map(|v| (v - c).norm()).fold(0.0, f64::max);
    Some((c.into(), r * (1.0 + SLACK)))
}

/// The vertices of a mesh file (m, in the file's frame, before any URDF `scale`), by its
/// extension: `.stl`, `.obj` or `.dae` (any case).
///
/// # Errors
/// A sentence saying why: the file cannot be read, is malformed, has no vertices, a vertex that
/// is not finite, or another extension.
pub fn mesh_vertices(path: &Path) -> Result<Vec<[f64; 3]>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let read_err = |e: std::io::Error| format!("cannot read {}: {e}", path.display());
    let vertices = match ext.as_str() {
        "stl" => {
            let mut file = std::fs::File::open(path).map_err(read_err)?;
            let mesh = stl_io::read_stl(&mut file)
                .map_err(|e| format!("not a valid STL file {}: {e}", path.display()))?;
            mesh.vertices
                .iter()
                .map(|v| v.0.map(f64::from))
                .collect::<Vec<_>>()
        }
        "obj" => {
            let text = std::fs::read(path).map_err(read_err)?;
            let options = tobj::LoadOptions {
                ignore_points: false,
                ignore_lines: false,
                ..Default::default()
            };
            let (models, _) = tobj::load_obj_buf(&mut text.as_slice(), &options, |_| {
                Err(tobj::LoadError::OpenFileFailed)
            })
            .map_err(|e| format!("not a valid OBJ file {}: {e}", path.display()))?;
            models
                .iter()
                .flat_map(|m| m.mesh.positions.chunks_exact(3))
                .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
                .collect()
        }
        "dae" => {
            let text = std::fs::read_to_string(path).map_err(read_err)?;
            dae_vertices(&text).map_err(|e| format!("COLLADA file {}: {e}", path.display()))?
        }
        _ => {
            return Err(format!(
                "{}: unsupported mesh format (bracing reads .stl, .obj and .dae)",
                path.display()
            ));
        }
    };
    if vertices.is_empty() {
        return Err(format!("{} has no vertices", path.display()));
    }
    if let Some(v) = vertices.iter().find(|v| !v.iter().all(|x| x.is_finite())) {
        return Err(format!(
            "{} has a vertex that is not finite: {v:?}",
            path.display()
        ));
    }
    Ok(vertices)
}

fn floats(node: Node) -> Result<Vec<f64>, String> {
    node.text()
        .unwrap_or("")
        .split_whitespace()
        .map(|w| {
            w.parse::<f64>()
                .map_err(|_| format!("<{}>: {w:?} is not a number", node.tag_name().name()))
        })
        .collect()
}

fn by_id<'a, 'i>(doc: &'a Document<'i>, url: &str) -> Option<Node<'a, 'i>> {
    let id = url.strip_prefix('#')?;
    doc.descendants().find(|n| n.attribute("id") == Some(id))
}

/// The positions of a `<geometry>`'s `<mesh>` (empty for other kinds, e.g. splines).
fn geometry_positions(doc: &Document, geometry: Node) -> Result<Vec<Vector3<f64>>, String> {
    let Some(mesh) = geometry.children().find(|n| n.has_tag_name("mesh")) else {
        return Ok(Vec::new());
    };
    let name = geometry.attribute("id").unwrap_or("?");
    let source_url = mesh
        .children()
        .find(|n| n.has_tag_name("vertices"))
        .and_then(|v| {
            v.children()
                .find(|i| i.has_tag_name("input") && i.attribute("semantic") == Some("POSITION"))
        })
        .and_then(|i| i.attribute("source"))
        .ok_or_else(|| format!("geometry {name:?} has no <vertices> POSITION input"))?;
    let source = by_id(doc, source_url)
        .ok_or_else(|| format!("geometry {name:?}: source {source_url:?} not found"))?;
    let array = source
        .children()
        .find(|n| n.has_tag_name("float_array"))
        .ok_or_else(|| format!("source {source_url:?} has no <float_array>"))?;
    let values = floats(array)?;
    let accessor = source.descendants().find(|n| n.has_tag_name("accessor"));
    let attr = |a: &str, default: usize| -> Result<usize, String> {
        match accessor.and_then(|n| n.attribute(a)) {
            None => Ok(default),
            Some(s) => s
                .parse()
                .map_err(|_| format!("<accessor {a}={s:?}> is not a count")),
        }
    };
    let stride = attr("stride", 3)?;
    let offset = attr("offset", 0)?;
    let count = attr("count", values.len().saturating_sub(offset) / stride.max(1))?;
    if stride < 3 || (count > 0 && offset + (count - 1) * stride + 3 > values.len()) {
        return Err(format!(
            "source {source_url:?}: {count} positions of stride {stride} do not fit its {} \
             numbers",
            values.len()
        ));
    }
    let all: Vec<Vector3<f64>> = (0..count)
        .map(|k| {
            let i = offset + k * stride;
            Vector3::new(values[i], values[i + 1], values[i + 2])
        })
        .collect();
    // Only the positions the primitives use (exporters leave unused ones in the arrays).
    let mut used = vec![false; all.len()];
    let mut any = false;
    for prim in mesh.children().filter(Node::is_element) {
        let inputs: Vec<Node> = prim
            .children()
            .filter(|n| n.has_tag_name("input"))
            .collect();
        let Some(vertex) = inputs
            .iter()
            .find(|i| i.attribute("semantic") == Some("VERTEX"))
        else {
            continue;
        };
        let offset_of = |i: &Node| i.attribute("offset").and_then(|o| o.parse::<usize>().ok());
        let own = offset_of(vertex).unwrap_or(0);
        let width = inputs.iter().filter_map(offset_of).max().unwrap_or(0) + 1;
        for p in prim.children().filter(|n| n.has_tag_name("p")) {
            for (k, word) in p.text().unwrap_or("").split_whitespace().enumerate() {
                if k % width != own {
                    continue;
                }
                let index: usize = word
                    .parse()
                    .map_err(|_| format!("geometry {name:?}: index {word:?} is not a count"))?;
                let slot = used.get_mut(index).ok_or_else(|| {
                    format!("geometry {name:?}: index {index} beyond its {count} positions")
                })?;
                *slot = true;
                any = true;
            }
        }
    }
    if !any {
        return Ok(all);
    }
    Ok(all
        .into_iter()
        .zip(used)
        .filter_map(|(v, u)| u.then_some(v))
        .collect())
}

/// A node's own transform: its transform elements composed in document order.
fn node_transform(node: Node) -> Result<Matrix4<f64>, String> {
    let mut t = Matrix4::identity();
    for e in node.children().filter(Node::is_element) {
        let v = || floats(e);
        let local = match e.tag_name().name() {
            "matrix" => {
                let m = v()?;
                if m.len() != 16 {
                    return Err(format!("<matrix> needs 16 numbers, got {}", m.len()));
                }
                Matrix4::from_row_slice(&m)
            }
            "translate" => match v()?.as_slice() {
                [x, y, z] => Matrix4::new_translation(&Vector3::new(*x, *y, *z)),
                other => return Err(format!("<translate> needs 3 numbers, got {other:?}")),
            },
            "scale" => match v()?.as_slice() {
                [x, y, z] => Matrix4::new_nonuniform_scaling(&Vector3::new(*x, *y, *z)),
                other => return Err(format!("<scale> needs 3 numbers, got {other:?}")),
            },
            "rotate" => match v()?.as_slice() {
                [x, y, z, deg] => {
                    let axis = Vector3::new(*x, *y, *z);
                    if !(axis.norm() > 0.0) {
                        Matrix4::identity()
                    } else {
                        Matrix4::from_axis_angle(
                            &nalgebra::Unit::new_normalize(axis),
                            deg.to_radians(),
                        )
                    }
                }
                other => return Err(format!("<rotate> needs 4 numbers, got {other:?}")),
            },
            tag @ ("lookat" | "skew") => {
                return Err(format!("the <{tag}> node transform is not supported"));
            }
            _ => continue,
        };
        t *= local;
    }
    Ok(t)
}

/// Every vertex position of a COLLADA document, placed by its scene (see the module docs).
fn dae_vertices(text: &str) -> Result<Vec<[f64; 3]>, String> {
    let doc = Document::parse(text).map_err(|e| e.to_string())?;
    let root = doc.root_element();
    if !root.has_tag_name("COLLADA") {
        return Err("the root element is not <COLLADA>".into());
    }
    let meter = match root
        .children()
        .find(|n| n.has_tag_name("asset"))
        .and_then(|a| a.children().find(|n| n.has_tag_name("unit")))
        .and_then(|u| u.attribute("meter"))
    {
        None => 1.0,
        Some(s) => match s.trim().parse::<f64>() {
            Ok(m) if m > 0.0 && m.is_finite() => m,
            _ => return Err(format!("<unit meter={s:?}> is not a positive number")),
        },
    };
    let mut cache: HashMap<&str, Vec<Vector3<f64>>> = HashMap::new();
    let mut out = Vec::new();
    let scene = root
        .children()
        .find(|n| n.has_tag_name("scene"))
        .and_then(|s| {
            s.children()
                .find(|n| n.has_tag_name("instance_visual_scene"))
        })
        .and_then(|i| i.attribute("url"))
        .and_then(|u| by_id(&doc, u))
        .or_else(|| doc.descendants().find(|n| n.has_tag_name("visual_scene")));
    let Some(scene) = scene else {
        for g in doc.descendants().filter(|n| n.has_tag_name("geometry")) {
            out.extend(geometry_positions(&doc, g)?.iter().map(|p| p * meter));
        }
        return Ok(out.into_iter().map(Into::into).collect());
    };
    // Depth-first over the node tree (explicit stack; instance_node depth bounded).
    let mut stack: Vec<(Node, Matrix4<f64>, usize)> = scene
        .children()
        .filter(|n| n.has_tag_name("node"))
        .map(|n| (n, Matrix4::identity(), 0))
        .collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > 64 {
            return Err("<node>s nested deeper than 64 (a cycle of <instance_node>?)".into());
        }
        let t = parent * node_transform(node)?;
        for c in node.children().filter(Node::is_element) {
            match c.tag_name().name() {
                "node" => stack.push((c, t, depth + 1)),
                "instance_node" => {
                    let url = c.attribute("url").unwrap_or("");
                    let n = by_id(&doc, url)
                        .ok_or_else(|| format!("<instance_node url={url:?}> not found"))?;
                    stack.push((n, t, depth + 1));
                }
                "instance_geometry" => {
                    let url = c.attribute("url").unwrap_or("");
                    if !cache.contains_key(url) {
                        let g = by_id(&doc, url)
                            .ok_or_else(|| format!("<instance_geometry url={url:?}> not found"))?;
                        cache.insert(url, geometry_positions(&doc, g)?);
                    }
                    for p in &cache[url] {
                        let w = t * Vector4::new(p.x, p.y, p.z, 1.0);
                        out.push(Vector3::new(w.x, w.y, w.z) * meter);
                    }
                }
                _ => {}
            }
        }
    }
    Ok(out.into_iter().map(Into::into).collect())
}

/// Where the mesh file `filename` of a URDF is (see the module docs): `Ok(path)` of an existing
/// file, or `Err(the paths tried)`.
///
/// `urdf_dir` is the URDF's folder (`None` for a URDF given as a string), `package_dirs` the
/// overlay's folders.
pub fn resolve_mesh(
    filename: &str,
    urdf_dir: Option<&Path>,
    package_dirs: &[PathBuf],
) -> Result<PathBuf, Vec<PathBuf>> {
    let mut tried = Vec::new();
    let mut check = |p: PathBuf| {
        if p.is_file() {
            Some(p)
        } else {
            tried.push(p);
            None
        }
    };
    if let Some(rest) = filename.strip_prefix("package://") {
        // `package:///NAME/…` (seen in the wild) is read as `package://NAME/…`, as Pinocchio does.
        let rest = rest.trim_start_matches('/');
        let (name, rest) = rest.split_once('/').unwrap_or((rest, ""));
        let env = |var: &str| -> Vec<PathBuf> {
            std::env::var_os(var)
                .map(|v| std::env::split_paths(&v).collect())
                .unwrap_or_default()
        };
        let roots = package_dirs.iter().cloned().chain(env("ROS_PACKAGE_PATH"));
        for dir in roots {
            if let Some(p) = check(dir.join(name).join(rest)) {
                return Ok(p);
            }
            if dir.file_name().is_some_and(|f| f == name) {
                if let Some(p) = check(dir.join(rest)) {
                    return Ok(p);
                }
            }
        }
        for prefix in env("AMENT_PREFIX_PATH") {
            if let Some(p) = check(prefix.join("share").join(name).join(rest)) {
                return Ok(p);
            }
        }
        let absolute = urdf_dir.map(|d| {
            let d = if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            };
            std::path::absolute(d).unwrap_or_else(|_| d.into())
        });
        for a in absolute.iter().flat_map(|d| d.ancestors()) {
            if a.file_name().is_some_and(|f| f == name) {
                if let Some(p) = check(a.join(rest)) {
                    return Ok(p);
                }
            }
        }
        return Err(tried);
    }
    let path = match filename.strip_prefix("file://") {
        Some(abs) => PathBuf::from(abs),
        None => match urdf_dir {
            Some(d) => d.join(filename),
            None => PathBuf::from(filename),
        },
    };
    check(path).ok_or(tried)
}
