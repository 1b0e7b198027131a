//! Particle frames: position, velocity, density and pressure of every fluid particle, in the
//! particles' original order (by id), so that frame k's vertex i is the same particle in every
//! frame — with emitters and sinks, which change the count, in ascending id order (the ids of
//! the rows are [`crate::Fluid::slots_by_id`]'s).

use std::io::Write;

use crate::fluid::Fluid;
use crate::vector::Vector;

/// One frame's particle data, by id, as 3-component vectors (z = 0 in 2D).
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleFrame {
    /// Dimension of the simulation (2 or 3).
    pub dimension: usize,
    /// Simulated time (s).
    pub time: f64,
    /// Positions (m).
    pub position: Vec<[f32; 3]>,
    /// Velocities (m/s).
    pub velocity: Vec<[f32; 3]>,
    /// Densities (kg/m³).
    pub density: Vec<f32>,
    /// Pressures (Pa).
    pub pressure: Vec<f32>,
}

impl ParticleFrame {
    /// The fluid's state, in ascending particle id order.
    pub fn from_fluid<V: Vector>(fluid: &Fluid<V>, time: f64) -> Self {
        Self::of_slots(fluid, time, &fluid.slots_by_id())
    }

    /// The particles of `fluid` in `slots`, in that order.
    fn of_slots<V: Vector>(fluid: &Fluid<V>, time: f64, slots: &[usize]) -> Self {
        Self {
            dimension: V::DIM,
            time,
            position: slots.iter().map(|&k| fluid.position[k].to_xyz()).collect(),
            velocity: slots.iter().map(|&k| fluid.velocity[k].to_xyz()).collect(),
            density: slots.iter().map(|&k| fluid.density[k]).collect(),
            pressure: slots.iter().map(|&k| fluid.pressure[k]).collect(),
        }
    }

    /// `n` particles at rest at the origin, to be filled by id.
    fn zeroed(dimension: usize, time: f64, n: usize) -> Self {
        Self {
            dimension,
            time,
            position: vec![[0.0; 3]; n],
            velocity: vec![[0.0; 3]; n],
            density: vec![0.0; n],
            pressure: vec![0.0; n],
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The particles of `fluid` that `keep(slot)` selects, by id: a piece of a frame split
    /// between ranks ([`write_pvtu`]), and the ids of its particles (ascending).
    pub fn piece_of<V: Vector>(fluid: &Fluid<V>, time: f64, keep: impl Fn(usize) -> bool) -> (Self, Vec<u32>) {
        let mut slots: Vec<usize> = (0..fluid.len()).filter(|&k| keep(k)).collect();
        slots.sort_unstable_by_key(|&k| fluid.id[k]);
        (Self::of_slots(fluid, time, &slots), slots.iter().map(|&k| fluid.id[k]).collect())
    }

    /// The whole frame from its pieces and their particles' ids: vertex i is particle i again.
    /// Every id from 0 to the total count must appear once.
    pub fn assemble(pieces: &[(ParticleFrame, Vec<u32>)]) -> Result<Self, String> {
        let n: usize = pieces.iter().map(|p| p.1.len()).sum();
        let first = pieces.first().ok_or("no pieces")?;
        let mut out = Self::zeroed(first.0.dimension, first.0.time, n);
        let mut seen = vec![false; n];
        for (piece, ids) in pieces {
            if ids.len() != piece.len() {
                return Err(format!("a piece has {} ids for {} particles", ids.len(), piece.len()));
            }
            for (k, &id) in ids.iter().enumerate() {
                let i = id as usize;
                if i >= n || std::mem::replace(&mut seen[i], true) {
                    return Err(format!("particle id {id} is out of range or in two pieces ({n} particles)"));
                }
                out.position[i] = piece.position[k];
                out.velocity[i] = piece.velocity[k];
                out.density[i] = piece.density[k];
                out.pressure[i] = piece.pressure[k];
            }
        }
        Ok(out)
    }

    /// VTK XML unstructured grid (`.vtu`), one VTK_VERTEX cell per particle, raw appended
    /// little-endian binary data; point data `velocity`, `speed`, `density`, `pressure`.
    pub fn write_vtu(&self, out: &mut dyn Write) -> std::io::Result<()> {
        self.write_vtu_with(None, out)
    }

    /// A piece of a split frame as `.vtu`: [`ParticleFrame::write_vtu`] with the point array
    /// `id` (UInt32), the particles' ids.
    pub fn write_vtu_piece(&self, ids: &[u32], out: &mut dyn Write) -> std::io::Result<()> {
        self.write_vtu_with(Some(("id", ids)), out)
    }

    /// [`ParticleFrame::write_vtu`] with one more point array, `name` (UInt32), one value per
    /// particle: the `body` of each body particle ([`crate::World::body_particles`]).
    pub fn write_vtu_with_field(&self, name: &str, values: &[u32], out: &mut dyn Write) -> std::io::Result<()> {
        self.write_vtu_with(Some((name, values)), out)
    }

    fn write_vtu_with(&self, extra: Option<(&str, &[u32])>, out: &mut dyn Write) -> std::io::Result<()> {
        let ids = extra.map(|(_, values)| values);
        let n = self.len();
        let mut arrays: Vec<(&str, &str, usize, usize)> = vec![
            ("velocity", "Float32", 3, 4),
            ("speed", "Float32", 1, 4),
            ("density", "Float32", 1, 4),
            ("pressure", "Float32", 1, 4),
            ("points", "Float32", 3, 4),
            ("connectivity", "Int64", 1, 8),
            ("offsets", "Int64", 1, 8),
            ("types", "UInt8", 1, 1),
        ];
        if let Some((name, _)) = extra {
            arrays.push((name, "UInt32", 1, 4));
        }
        let mut offsets = vec![0usize; arrays.len()];
        let mut offset = 0;
        for (k, &(_, _, components, size)) in arrays.iter().enumerate() {
            offsets[k] = offset;
            offset += 8 + n * components * size;
        }
        let tag = |k: usize| {
            let (name, ty, components, _) = arrays[k];
            format!(
                "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"appended\" offset=\"{}\"/>",
                offsets[k]
            )
        };
        writeln!(out, "<?xml version=\"1.0\"?>")?;
        writeln!(
            out,
            "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        )?;
        writeln!(out, "<UnstructuredGrid>")?;
        writeln!(
            out,
            "<FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>\
             <DataArray type=\"Int32\" Name=\"Dimension\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray></FieldData>",
            self.time, self.dimension
        )?;
        writeln!(out, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">")?;
        writeln!(out, "<PointData Scalars=\"density\" Vectors=\"velocity\">")?;
        for k in 0..4 {
            writeln!(out, "{}", tag(k))?;
        }
        if ids.is_some() {
            writeln!(out, "{}", tag(8))?;
        }
        writeln!(out, "</PointData>")?;
        writeln!(out, "<Points>{}</Points>", tag(4))?;
        writeln!(out, "<Cells>{}{}{}</Cells>", tag(5), tag(6), tag(7))?;
        writeln!(out, "</Piece>")?;
        writeln!(out, "</UnstructuredGrid>")?;
        write!(out, "<AppendedData encoding=\"raw\">_")?;
        let block = |out: &mut dyn Write, bytes: usize| out.write_all(&(bytes as u64).to_le_bytes());
        let floats = |out: &mut dyn Write, values: &mut dyn Iterator<Item = f32>| -> std::io::Result<()> {
            for v in values {
                out.write_all(&v.to_le_bytes())?;
            }
            Ok(())
        };
        block(out, n * 12)?;
        floats(out, &mut self.velocity.iter().flatten().copied())?;
        block(out, n * 4)?;
        floats(out, &mut self.velocity.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()))?;
        block(out, n * 4)?;
        floats(out, &mut self.density.iter().copied())?;
        block(out, n * 4)?;
        floats(out, &mut self.pressure.iter().copied())?;
        block(out, n * 12)?;
        floats(out, &mut self.position.iter().flatten().copied())?;
        block(out, n * 8)?;
        for i in 0..n as i64 {
            out.write_all(&i.to_le_bytes())?;
        }
        block(out, n * 8)?;
        for i in 1..=n as i64 {
            out.write_all(&i.to_le_bytes())?;
        }
        block(out, n)?;
        out.write_all(&vec![1u8; n])?;
        if let Some(ids) = ids {
            block(out, n * 4)?;
            for id in ids {
                out.write_all(&id.to_le_bytes())?;
            }
        }
        writeln!(out, "\n</AppendedData>")?;
        writeln!(out, "</VTKFile>")
    }

    /// Reads a `.vtu` written by [`ParticleFrame::write_vtu`] (raw appended data, UInt64
    /// headers).
    pub fn read_vtu(bytes: &[u8]) -> Result<Self, String> {
        Self::read_vtu_piece(bytes).map(|(frame, _)| frame)
    }

    /// Reads a `.vtu` as [`ParticleFrame::read_vtu`], with the particles' ids when it is a
    /// piece ([`ParticleFrame::write_vtu_piece`]).
    pub fn read_vtu_piece(bytes: &[u8]) -> Result<(Self, Option<Vec<u32>>), String> {
        let marker = b"<AppendedData encoding=\"raw\">_";
        let start = bytes
            .windows(marker.len())
            .position(|w| w == marker)
            .ok_or("not an eddy .vtu file: no raw appended data")?
            + marker.len();
        let header = std::str::from_utf8(&bytes[..start]).map_err(|_| "the XML header is not UTF-8")?;
        let attribute = |tag: &str, name: &str| -> Option<String> {
            let at = header.find(tag)?;
            let rest = &header[at..];
            let key = format!("{name}=\"");
            let from = rest.find(&key)? + key.len();
            Some(rest[from..from + rest[from..].find('"')?].to_string())
        };
        let n: usize = attribute("<Piece", "NumberOfPoints").and_then(|v| v.parse().ok()).ok_or("no NumberOfPoints")?;
        let ascii = |name: &str| -> Option<String> {
            let at = header.find(&format!("Name=\"{name}\""))?;
            let rest = &header[at..];
            let from = rest.find('>')? + 1;
            Some(rest[from..from + rest[from..].find('<')?].trim().to_string())
        };
        let time: f64 = ascii("TimeValue").and_then(|v| v.parse().ok()).unwrap_or(0.0);
        let dimension: usize = ascii("Dimension").and_then(|v| v.parse().ok()).unwrap_or(3);
        let array = |name: &str, components: usize| -> Result<Vec<f32>, String> {
            let offset: usize = attribute(&format!("Name=\"{name}\""), "offset")
                .and_then(|v| v.parse().ok())
                .ok_or(format!("no array {name}"))?;
            let from = start + offset + 8;
            let to = from + n * components * 4;
            let data = bytes.get(from..to).ok_or(format!("the array {name} is cut short"))?;
            Ok(data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        };
        let triples = |v: Vec<f32>| v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
        let ids = if header.contains("Name=\"id\"") {
            Some(array("id", 1)?.into_iter().map(f32::to_bits).collect())
        } else {
            None
        };
        let frame = Self {
            dimension,
            time,
            position: triples(array("points", 3)?),
            velocity: triples(array("velocity", 3)?),
            density: array("density", 1)?,
            pressure: array("pressure", 1)?,
        };
        Ok((frame, ids))
    }

    /// Binary little-endian PLY: vertices with x y z, vx vy vz, density, pressure (floats).
    pub fn write_ply(&self, out: &mut dyn Write) -> std::io::Result<()> {
        self.write_ply_with(None, out)
    }

    /// [`ParticleFrame::write_ply`] with one more vertex property, `name` (uint), after the
    /// floats: the `body` of each body particle.
    pub fn write_ply_with_field(&self, name: &str, values: &[u32], out: &mut dyn Write) -> std::io::Result<()> {
        self.write_ply_with(Some((name, values)), out)
    }

    fn write_ply_with(&self, extra: Option<(&str, &[u32])>, out: &mut dyn Write) -> std::io::Result<()> {
        writeln!(out, "ply")?;
        writeln!(out, "format binary_little_endian 1.0")?;
        writeln!(out, "comment eddy SPH particles, t = {} s, {}D", self.time, self.dimension)?;
        writeln!(out, "element vertex {}", self.len())?;
        for name in ["x", "y", "z", "vx", "vy", "vz", "density", "pressure"] {
            writeln!(out, "property float {name}")?;
        }
        if let Some((name, _)) = extra {
            writeln!(out, "property uint {name}")?;
        }
        writeln!(out, "end_header")?;
        let mut record = [0u8; 36];
        let size = if extra.is_some() { 36 } else { 32 };
        for i in 0..self.len() {
            let values = [
                self.position[i][0],
                self.position[i][1],
                self.position[i][2],
                self.velocity[i][0],
                self.velocity[i][1],
                self.velocity[i][2],
                self.density[i],
                self.pressure[i],
            ];
            for (k, v) in values.iter().enumerate() {
                record[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
            }
            if let Some((_, extra)) = extra {
                record[32..].copy_from_slice(&extra[i].to_le_bytes());
            }
            out.write_all(&record[..size])?;
        }
        Ok(())
    }

    /// Reads a PLY written by [`ParticleFrame::write_ply`] (binary little-endian, eight float
    /// properties per vertex). The dimension is taken from the comment line (3 if absent).
    pub fn read_ply(bytes: &[u8]) -> Result<Self, String> {
        let marker = b"end_header\n";
        let end = bytes.windows(marker.len()).position(|w| w == marker).ok_or("not a PLY file: no end_header")?
            + marker.len();
        let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "the PLY header is not text")?;
        if !header.contains("format binary_little_endian 1.0") {
            return Err("only binary little-endian PLY files are read".into());
        }
        let n: usize = header
            .lines()
            .find_map(|l| l.strip_prefix("element vertex "))
            .and_then(|v| v.trim().parse().ok())
            .ok_or("no vertex count")?;
        let properties: Vec<&str> = header.lines().filter_map(|l| l.strip_prefix("property float ")).collect();
        if properties != ["x", "y", "z", "vx", "vy", "vz", "density", "pressure"] {
            return Err(format!("expected the properties x y z vx vy vz density pressure, found {properties:?}"));
        }
        let body = bytes.get(end..end + 32 * n).ok_or("the vertex data is cut short")?;
        let dimension = if header.contains(", 2D") { 2 } else { 3 };
        let time = header
            .lines()
            .find_map(|l| l.strip_prefix("comment eddy SPH particles, t = "))
            .and_then(|l| l.split(' ').next())
            .and_then(|t| t.parse().ok())
            .unwrap_or(0.0);
        let mut frame = Self {
            dimension,
            time,
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            density: Vec::with_capacity(n),
            pressure: Vec::with_capacity(n),
        };
        for record in body.chunks_exact(32) {
            let v: [f32; 8] =
                std::array::from_fn(|k| f32::from_le_bytes(record[4 * k..4 * k + 4].try_into().expect("4 bytes")));
            frame.position.push([v[0], v[1], v[2]]);
            frame.velocity.push([v[3], v[4], v[5]]);
            frame.density.push(v[6]);
            frame.pressure.push(v[7]);
        }
        Ok(frame)
    }

    /// CSV with a header: id, x, y, (z), vx, vy, (vz), density, pressure.
    pub fn write_csv(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let d = self.dimension;
        let axes = ["x", "y", "z"];
        let mut header = vec!["id".to_string()];
        header.extend(axes[..d].iter().map(|a| a.to_string()));
        header.extend(axes[..d].iter().map(|a| format!("v{a}")));
        header.extend(["density".to_string(), "pressure".to_string()]);
        writeln!(out, "{}", header.join(","))?;
        for i in 0..self.len() {
            write!(out, "{i}")?;
            for a in 0..d {
                write!(out, ",{}", self.position[i][a])?;
            }
            for a in 0..d {
                write!(out, ",{}", self.velocity[i][a])?;
            }
            writeln!(out, ",{},{}", self.density[i], self.pressure[i])?;
        }
        Ok(())
    }
}

/// A parallel VTK unstructured grid (`.pvtu`) of `pieces` (paths relative to it, each written
/// by [`ParticleFrame::write_vtu_piece`]): ParaView reads it as one frame of all the pieces.
pub fn write_pvtu(out: &mut dyn Write, time: f64, dimension: usize, pieces: &[String]) -> std::io::Result<()> {
    writeln!(out, "<?xml version=\"1.0\"?>")?;
    writeln!(
        out,
        "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(out, "<PUnstructuredGrid GhostLevel=\"0\">")?;
    writeln!(
        out,
        "<FieldData><DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{time}</DataArray>\
         <DataArray type=\"Int32\" Name=\"Dimension\" NumberOfTuples=\"1\" format=\"ascii\">{dimension}</DataArray></FieldData>"
    )?;
    writeln!(out, "<PPointData Scalars=\"density\" Vectors=\"velocity\">")?;
    for (name, ty, components) in [
        ("velocity", "Float32", 3),
        ("speed", "Float32", 1),
        ("density", "Float32", 1),
        ("pressure", "Float32", 1),
        ("id", "UInt32", 1),
    ] {
        writeln!(out, "<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\"/>")?;
    }
    writeln!(out, "</PPointData>")?;
    writeln!(out, "<PPoints><PDataArray type=\"Float32\" Name=\"points\" NumberOfComponents=\"3\"/></PPoints>")?;
    for piece in pieces {
        writeln!(out, "<Piece Source=\"{piece}\"/>")?;
    }
    writeln!(out, "</PUnstructuredGrid>")?;
    writeln!(out, "</VTKFile>")
}

/// The pieces a `.pvtu` lists (its `Piece Source` paths, relative to it).
pub fn pvtu_pieces(text: &str) -> Vec<String> {
    text.match_indices("<Piece Source=\"")
        .filter_map(|(at, key)| {
            let rest = &text[at + key.len()..];
            rest.find('"').map(|end| rest[..end].to_string())
        })
        .collect()
}

/// A ParaView collection (`.pvd`) listing `(time, file)` frames, so ParaView opens the whole
/// sequence with its times.
pub fn write_pvd(out: &mut dyn Write, frames: &[(f64, String)]) -> std::io::Result<()> {
    writeln!(out, "<?xml version=\"1.0\"?>")?;
    writeln!(out, "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">")?;
    writeln!(out, "<Collection>")?;
    for (time, file) in frames {
        writeln!(out, "<DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>")?;
    }
    writeln!(out, "</Collection>")?;
    writeln!(out, "</VTKFile>")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> ParticleFrame {
        ParticleFrame {
            dimension: 2,
            time: 0.5,
            position: vec![[0.0, 1.0, 0.0], [2.0, 3.0, 0.0]],
            velocity: vec![[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]],
            density: vec![1000.0, 1001.0],
            pressure: vec![0.0, 5.0],
        }
    }

    #[test]
    fn pieces_with_ids_assemble_into_the_frame() {
        let whole = frame();
        let mut fluid = crate::Fluid::new(vec![glam::Vec2::new(2.0, 3.0), glam::Vec2::new(0.0, 1.0)], 1.0, 0.0);
        fluid.id = vec![1, 0];
        fluid.velocity = vec![glam::Vec2::ZERO, glam::Vec2::new(3.0, 4.0)];
        fluid.density = vec![1001.0, 1000.0];
        fluid.pressure = vec![5.0, 0.0];
        let pieces: Vec<(ParticleFrame, Vec<u32>)> =
            (0..2).map(|r| ParticleFrame::piece_of(&fluid, 0.5, |k| k == r)).collect();
        assert_eq!(pieces[0].1, vec![1]);
        // Each piece through its file and back.
        let read: Vec<(ParticleFrame, Vec<u32>)> = pieces
            .iter()
            .map(|(piece, ids)| {
                let mut bytes = Vec::new();
                piece.write_vtu_piece(ids, &mut bytes).unwrap();
                let (back, back_ids) = ParticleFrame::read_vtu_piece(&bytes).unwrap();
                (back, back_ids.expect("a piece has ids"))
            })
            .collect();
        assert_eq!(ParticleFrame::assemble(&read).unwrap(), whole);
        assert!(ParticleFrame::assemble(&[read[0].clone(), read[0].clone()]).is_err(), "an id twice");
        // A whole frame's file has no ids, and reads as before.
        let mut bytes = Vec::new();
        whole.write_vtu(&mut bytes).unwrap();
        assert_eq!(ParticleFrame::read_vtu_piece(&bytes).unwrap(), (whole, None));
        let mut pvtu = Vec::new();
        write_pvtu(&mut pvtu, 0.5, 2, &["a_0.vtu".into(), "a_1.vtu".into()]).unwrap();
        let text = String::from_utf8(pvtu).unwrap();
        assert!(text.contains("PUnstructuredGrid") && text.contains("Name=\"id\""));
        assert_eq!(pvtu_pieces(&text), vec!["a_0.vtu", "a_1.vtu"]);
    }

    #[test]
    fn ply_has_header_and_records() {
        let mut bytes = Vec::new();
        frame().write_ply(&mut bytes).unwrap();
        let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        assert_eq!(bytes.len() - end, 2 * 32);
        let y1 = f32::from_le_bytes(bytes[end + 36..end + 40].try_into().unwrap());
        assert_eq!(y1, 3.0);
        assert_eq!(ParticleFrame::read_ply(&bytes).unwrap(), frame());
    }

    #[test]
    fn vtu_offsets_match_the_appended_blocks() {
        let mut bytes = Vec::new();
        frame().write_vtu(&mut bytes).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let start = text.find("encoding=\"raw\">_").unwrap() + "encoding=\"raw\">_".len();
        // The speed block (second) starts after the velocity block: 8 + 2·12 bytes.
        assert!(text.contains("Name=\"speed\" NumberOfComponents=\"1\" format=\"appended\" offset=\"32\""));
        let speed = f32::from_le_bytes(bytes[start + 32 + 8..start + 32 + 12].try_into().unwrap());
        assert_eq!(speed, 5.0);
        assert!(text.trim_end().ends_with("</VTKFile>"));
        assert_eq!(ParticleFrame::read_vtu(&bytes).unwrap(), frame());
    }

    #[test]
    fn csv_has_one_line_per_particle() {
        let mut bytes = Vec::new();
        frame().write_csv(&mut bytes).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let lines: Vec<_> = text.lines().collect();
        assert_eq!(lines[0], "id,x,y,vx,vy,density,pressure");
        assert_eq!(lines[2], "1,2,3,0,0,1001,5");
    }
}
