//! Generators of shell decks from a few keys: the single-cell box girder
//! (deck slab with cantilevers, two webs, bottom slab, diaphragms at every
//! support) and the slab on girders (a shell slab on eccentric frame
//! girders), straight or curved in plan, one span or continuous.
//!
//! Meshes are structured: stations at equal divisions of each span no longer
//! than the element size (supports are stations), and node lines on every
//! deck edge, web and girder line, with the intervals between them divided
//! equally. Every node has the frame of its station (tangent, left normal,
//! up), so bearings on a curved deck are plain restraints and DOF 2 is the
//! vertical displacement.

use nalgebra::{Matrix3, Vector3};

use crate::frame::MemberProperties;
use crate::params::BridgeParams;
use crate::shell::deck::{DeckKind, ShellDeck, Surface};
use crate::shell::element::ShellSection;
use crate::shell::model::{BeamKind, Part, ShellBuilder};
use crate::shell::params::{
    BoxGirderParams, LongitudinalRestraint, ShellMeshParams, SlabOnGirderParams,
};

/// Stations of each span divided into equal elements no longer than `h`, and
/// the support stations' indices.
#[must_use]
pub fn stations(spans: &[f64], h: f64) -> (Vec<f64>, Vec<usize>) {
    crate::beam::span_stations_by(spans, |l| ((l / h) - 1e-9).ceil().max(1.0) as usize)
}

/// Offsets dividing each interval between consecutive `keys` into equal
/// parts no longer than `h` (keys ascending, all kept).
#[must_use]
pub fn lines(keys: &[f64], h: f64, even: &[bool]) -> Vec<f64> {
    let mut out = vec![keys[0]];
    for (i, w) in keys.windows(2).enumerate() {
        let gap = w[1] - w[0];
        let mut n = ((gap / h) - 1e-9).ceil().max(1.0) as usize;
        if even.get(i).copied().unwrap_or(false) && n % 2 == 1 {
            n += 1;
        }
        for e in 1..=n {
            out.push(if e == n {
                w[1]
            } else {
                w[0] + gap * e as f64 / n as f64
            });
        }
    }
    out
}

/// Plan position and node frame at station `s`, offset `y`, height `z`.
fn place(radius: Option<f64>, s: f64, y: f64, z: f64) -> (Vector3<f64>, Matrix3<f64>) {
    let (x, yy, tx, ty) = match radius {
        None => (s, y, 1.0, 0.0),
        Some(r) => {
            let th = s / r;
            (
                (r - y) * th.sin(),
                r - (r - y) * th.cos(),
                th.cos(),
                th.sin(),
            )
        }
    };
    (
        Vector3::new(x, yy, z),
        Matrix3::new(tx, ty, 0.0, -ty, tx, 0.0, 0.0, 0.0, 1.0),
    )
}

fn mass_only(kgpm: f64) -> MemberProperties {
    MemberProperties {
        ea: 0.0,
        ei_vertical: 0.0,
        ei_lateral: 0.0,
        gj: 0.0,
        mass_per_length: kgpm,
        polar_mass: 0.0,
        shear_vertical: None,
        shear_lateral: None,
    }
}

/// Problems of the generated mesh worth a warning (with their location).
fn quality(deck: &ShellDeck) -> Vec<String> {
    let mut w = Vec::new();
    let m = &deck.model;
    let mut worst_aspect = (0.0, 0);
    let mut worst_warp = (0.0, 0);
    for (i, s) in m.shells.iter().enumerate() {
        let a = s.element.aspect_ratio();
        if a > worst_aspect.0 {
            worst_aspect = (a, i);
        }
        let wp = s.element.warping();
        if wp > worst_warp.0 {
            worst_warp = (wp, i);
        }
    }
    let at = |i: usize| {
        let s = &m.shells[i];
        let c = s.element.centre;
        format!(
            "element {i} ({}, station {:.2} m, centre ({:.2}, {:.2}, {:.2}) m)",
            s.part.name(),
            deck.stations_m[deck.node_station[s.nodes[0]]],
            c.x,
            c.y,
            c.z
        )
    };
    if worst_aspect.0 > 5.0 {
        w.push(format!(
            "shell mesh: aspect ratio {:.1} (> 5) at {}; reduce bridge.shell.element_size_m",
            worst_aspect.0,
            at(worst_aspect.1)
        ));
    }
    if worst_warp.0 > 0.01 {
        w.push(format!(
            "shell mesh: warping {:.3} (> 0.01 of the element size) at {}",
            worst_warp.0,
            at(worst_warp.1)
        ));
    }
    w
}

/// Generates the box girder of `p` (validated).
#[must_use]
pub fn box_girder(
    p: &BridgeParams,
    b: &BoxGirderParams,
    mesh: &ShellMeshParams,
) -> (ShellDeck, Vec<String>) {
    let h = mesh.element_size_m;
    let (st, supports) = stations(&p.spans, h);
    let ns = st.len();
    let (w2, yt, yb, hw) = (
        b.deck_width_m / 2.0,
        b.web_spacing_top_m / 2.0,
        b.web_spacing_bottom() / 2.0,
        b.web_height(),
    );
    let cant = w2 - yt > 1e-9;
    let keys: Vec<f64> = if cant {
        vec![-w2, -yt, yt, w2]
    } else {
        vec![-yt, yt]
    };
    let even: Vec<bool> = if cant {
        vec![false, true, false]
    } else {
        vec![true]
    };
    let deck_lines = lines(&keys, h, &even);
    let jr = deck_lines
        .iter()
        .position(|&y| (y + yt).abs() < 1e-9)
        .expect("web line");
    let jl = deck_lines
        .iter()
        .position(|&y| (y - yt).abs() < 1e-9)
        .expect("web line");
    let nd = jl - jr;
    let bottom_lines: Vec<f64> = (0..=nd)
        .map(|i| -yb + 2.0 * yb * i as f64 / nd as f64)
        .collect();
    let web_len = (hw * hw + (yt - yb).powi(2)).sqrt();
    // Section centroid (elastic, one material), below the deck mid-surface.
    let a_top = b.deck_width_m * b.top_slab_thickness_m;
    let a_bot = 2.0 * yb * b.bottom_slab_thickness_m;
    let a_web = 2.0 * web_len * b.web_thickness_m;
    let zc = (a_bot * -hw + a_web * (-hw / 2.0)) / (a_top + a_bot + a_web);
    // Web node levels as fractions of the web height, deck (0) to bottom
    // slab (1); a centroid restraint gets a node row at the centroid.
    let mut levels: Vec<f64> = {
        let n = ((web_len / h) - 1e-9).ceil().max(2.0) as usize;
        (0..=n).map(|l| l as f64 / n as f64).collect()
    };
    let centroid_level = (b.longitudinal_restraint == LongitudinalRestraint::Centroid).then(|| {
        let f = -zc / hw;
        match levels.iter().position(|&l| (l - f).abs() < 1e-9) {
            Some(l) => l,
            None => {
                let l = levels.partition_point(|&x| x < f);
                levels.insert(l, f);
                l
            }
        }
    });
    let nw = levels.len() - 1;
    let mat = b.material;
    let sec = |t: f64, added: f64| ShellSection {
        thickness_m: t,
        e_pa: mat.e_pa,
        poisson: mat.poisson,
        density_kgpm3: mat.density_kgpm3,
        added_mass_kgpm2: added,
    };
    let top = sec(b.top_slab_thickness_m, b.surfacing_kgpm2);
    let bottom = sec(b.bottom_slab_thickness_m, 0.0);
    let web = sec(b.web_thickness_m, 0.0);
    let diaphragm = sec(b.diaphragm_thickness_m, 0.0);
    let mut m = ShellBuilder::default();
    let mut node_station = Vec::new();
    let mut add = |m: &mut ShellBuilder, k: usize, y: f64, z: f64| {
        let (x, q) = place(b.radius_m, st[k], y, z);
        node_station.push(k);
        m.node(x, q)
    };
    let nl = deck_lines.len();
    let mut deck_nodes = vec![0; nl * ns];
    let mut bottom_nodes = vec![0; (nd + 1) * ns];
    // Web nodes per side: level l = 0 (deck) … nw (bottom).
    let mut webs = [vec![0; (nw + 1) * ns], vec![0; (nw + 1) * ns]];
    for k in 0..ns {
        for (j, &y) in deck_lines.iter().enumerate() {
            deck_nodes[j * ns + k] = add(&mut m, k, y, 0.0);
        }
        for (j, &y) in bottom_lines.iter().enumerate() {
            bottom_nodes[j * ns + k] = add(&mut m, k, y, -hw);
        }
        for (side, (jd, jb)) in [(jr, 0), (jl, nd)].into_iter().enumerate() {
            webs[side][k] = deck_nodes[jd * ns + k];
            webs[side][nw * ns + k] = bottom_nodes[jb * ns + k];
            let (y0, y1) = (deck_lines[jd], bottom_lines[jb]);
            for l in 1..nw {
                let f = levels[l];
                webs[side][l * ns + k] = add(&mut m, k, y0 + f * (y1 - y0), -f * hw);
            }
        }
    }
    let mut deck_elements = Vec::new();
    for j in 0..nl - 1 {
        let part = if j < jr || j >= jl {
            Part::Cantilever
        } else {
            Part::DeckSlab
        };
        for k in 0..ns - 1 {
            let n = |jj: usize, kk: usize| deck_nodes[jj * ns + kk];
            deck_elements.push(m.shells.len());
            m.shell(
                [n(j, k), n(j, k + 1), n(j + 1, k + 1), n(j + 1, k)],
                top,
                part,
            );
        }
    }
    let mut bottom_elements = Vec::new();
    for j in 0..nd {
        for k in 0..ns - 1 {
            let n = |jj: usize, kk: usize| bottom_nodes[jj * ns + kk];
            bottom_elements.push(m.shells.len());
            m.shell(
                [n(j, k), n(j, k + 1), n(j + 1, k + 1), n(j + 1, k)],
                bottom,
                Part::BottomSlab,
            );
        }
    }
    for side in &webs {
        for l in 0..nw {
            for k in 0..ns - 1 {
                let n = |ll: usize, kk: usize| side[ll * ns + kk];
                m.shell(
                    [n(l, k), n(l, k + 1), n(l + 1, k + 1), n(l + 1, k)],
                    web,
                    Part::Web,
                );
            }
        }
    }
    // Diaphragms at the supports: the cell's cross-section, structured.
    for &k in &supports {
        let mut grid = vec![0usize; (nd + 1) * (nw + 1)];
        for i in 0..=nd {
            for l in 0..=nw {
                grid[i * (nw + 1) + l] = if l == 0 {
                    deck_nodes[(jr + i) * ns + k]
                } else if l == nw {
                    bottom_nodes[i * ns + k]
                } else if i == 0 {
                    webs[0][l * ns + k]
                } else if i == nd {
                    webs[1][l * ns + k]
                } else {
                    let f = levels[l];
                    let (y0, y1) = (deck_lines[jr + i], bottom_lines[i]);
                    add(&mut m, k, y0 + f * (y1 - y0), -f * hw)
                };
            }
        }
        for i in 0..nd {
            for l in 0..nw {
                let g = |ii: usize, ll: usize| grid[ii * (nw + 1) + ll];
                m.shell(
                    [g(i, l), g(i + 1, l), g(i + 1, l + 1), g(i, l + 1)],
                    diaphragm,
                    Part::Diaphragm,
                );
            }
        }
    }
    if b.barrier_kgpm > 0.0 {
        for j in [0, nl - 1] {
            for k in 0..ns - 1 {
                let (a, c) = (deck_nodes[j * ns + k], deck_nodes[j * ns + k + 1]);
                m.beam(
                    a,
                    c,
                    Vector3::zeros(),
                    Vector3::zeros(),
                    mass_only(b.barrier_kgpm),
                    BeamKind::LineMass,
                );
            }
        }
    }
    // Bearings under the webs: vertical at both, lateral under the right
    // web; longitudinal under the right web of the fixed line (or on that
    // web at the centroid).
    for (line, &k) in supports.iter().enumerate() {
        let (r, l) = (bottom_nodes[k], bottom_nodes[nd * ns + k]);
        m.restrain(r, 2, Some(line));
        m.restrain(l, 2, Some(line));
        m.restrain(r, 1, None);
        if line == b.fixed_bearing_support {
            match centroid_level {
                None => m.restrain(r, 0, None),
                Some(lc) => m.restrain(webs[0][lc * ns + k], 0, None),
            }
        }
    }
    let model = m.assemble();
    let deck = ShellDeck {
        model,
        kind: DeckKind::BoxGirder,
        supports_m: supports.iter().map(|&k| st[k]).collect(),
        deck: Surface {
            lines_m: deck_lines,
            nodes: deck_nodes,
            elements: deck_elements,
            thickness_m: b.top_slab_thickness_m,
        },
        bottom: Some((
            Surface {
                lines_m: bottom_lines,
                nodes: bottom_nodes,
                elements: bottom_elements,
                thickness_m: b.bottom_slab_thickness_m,
            },
            -hw,
        )),
        stations_m: st,
        lines_m: vec![0.0],
        web_lines: vec![jr, jl],
        deck_width_m: b.deck_width_m,
        radius_m: b.radius_m,
        element_size_m: h,
        centroid_z_m: zc,
        node_station,
        girder_depths: Vec::new(),
    };
    let warnings = quality(&deck);
    (deck, warnings)
}

/// Generates the slab-on-girder deck of `p` (validated).
#[must_use]
pub fn slab_on_girder(
    p: &BridgeParams,
    g: &SlabOnGirderParams,
    mesh: &ShellMeshParams,
) -> (ShellDeck, Vec<String>) {
    let h = mesh.element_size_m;
    let (st, supports) = stations(&p.spans, h);
    let ns = st.len();
    let w2 = g.deck_width_m / 2.0;
    let girders = g.sorted_girders();
    let mut keys = vec![-w2];
    for gd in &girders {
        if (gd.offset_m - keys[keys.len() - 1]).abs() > 1e-9 {
            keys.push(gd.offset_m);
        }
    }
    if (w2 - keys[keys.len() - 1]).abs() > 1e-9 {
        keys.push(w2);
    }
    let deck_lines = lines(&keys, h, &[]);
    let line_of = |y: f64| {
        deck_lines
            .iter()
            .position(|&x| (x - y).abs() < 1e-9)
            .expect("girder line")
    };
    let gl: Vec<usize> = girders.iter().map(|gd| line_of(gd.offset_m)).collect();
    let mat = g.material;
    let slab = ShellSection {
        thickness_m: g.slab_thickness_m,
        e_pa: mat.e_pa,
        poisson: mat.poisson,
        density_kgpm3: mat.density_kgpm3,
        added_mass_kgpm2: g.surfacing_kgpm2,
    };
    let mut m = ShellBuilder::default();
    let mut node_station = Vec::new();
    let nl = deck_lines.len();
    let mut deck_nodes = vec![0; nl * ns];
    for k in 0..ns {
        for (j, &y) in deck_lines.iter().enumerate() {
            let (x, q) = place(g.radius_m, st[k], y, 0.0);
            node_station.push(k);
            deck_nodes[j * ns + k] = m.node(x, q);
        }
    }
    let (first, last) = (gl[0], gl[gl.len() - 1]);
    let mut deck_elements = Vec::new();
    for j in 0..nl - 1 {
        let part = if j < first || j >= last {
            Part::Cantilever
        } else {
            Part::DeckSlab
        };
        for k in 0..ns - 1 {
            let n = |jj: usize, kk: usize| deck_nodes[jj * ns + kk];
            deck_elements.push(m.shells.len());
            m.shell(
                [n(j, k), n(j, k + 1), n(j + 1, k + 1), n(j + 1, k)],
                slab,
                part,
            );
        }
    }
    for (gi, gd) in girders.iter().enumerate() {
        let props = MemberProperties::from_section(&gd.section);
        let e = Vector3::new(0.0, 0.0, -gd.centroid_below_slab_m);
        for k in 0..ns - 1 {
            let (a, c) = (deck_nodes[gl[gi] * ns + k], deck_nodes[gl[gi] * ns + k + 1]);
            m.beam(a, c, e, e, props, BeamKind::Girder(gi));
        }
    }
    if let Some(x) = &g.cross_beams {
        let props = MemberProperties::from_section(&x.section);
        let length = st[ns - 1];
        let wanted: Vec<f64> = match x.count {
            Some(n) => (0..n).map(|i| length * i as f64 / (n - 1) as f64).collect(),
            None => x.stations_m.clone(),
        };
        let mut ks: Vec<usize> = wanted
            .iter()
            .map(|&s| {
                (0..ns)
                    .min_by(|&a, &b| (st[a] - s).abs().total_cmp(&(st[b] - s).abs()))
                    .expect("stations")
            })
            .collect();
        ks.dedup();
        for k in ks {
            for gi in 0..girders.len().saturating_sub(1) {
                let (a, c) = (deck_nodes[gl[gi] * ns + k], deck_nodes[gl[gi + 1] * ns + k]);
                m.beam(
                    a,
                    c,
                    Vector3::new(0.0, 0.0, -girders[gi].centroid_below_slab_m),
                    Vector3::new(0.0, 0.0, -girders[gi + 1].centroid_below_slab_m),
                    props,
                    BeamKind::CrossBeam,
                );
            }
        }
    }
    if g.barrier_kgpm > 0.0 {
        for j in [0, nl - 1] {
            for k in 0..ns - 1 {
                let (a, c) = (deck_nodes[j * ns + k], deck_nodes[j * ns + k + 1]);
                m.beam(
                    a,
                    c,
                    Vector3::zeros(),
                    Vector3::zeros(),
                    mass_only(g.barrier_kgpm),
                    BeamKind::LineMass,
                );
            }
        }
    }
    // Bearings under every girder: vertical and lateral fixed, longitudinal
    // fixed on one line (`fixed_bearing_support`, default the first: the
    // grillage's layout).
    for (line, &k) in supports.iter().enumerate() {
        for &j in &gl {
            let n = deck_nodes[j * ns + k];
            m.restrain(n, 2, Some(line));
            m.restrain(n, 1, None);
            if line == g.fixed_bearing_support {
                m.restrain(n, 0, None);
            }
        }
    }
    let model = m.assemble();
    let deck = ShellDeck {
        model,
        kind: DeckKind::SlabOnGirder,
        supports_m: supports.iter().map(|&k| st[k]).collect(),
        deck: Surface {
            lines_m: deck_lines,
            nodes: deck_nodes,
            elements: deck_elements,
            thickness_m: g.slab_thickness_m,
        },
        bottom: None,
        stations_m: st,
        lines_m: girders.iter().map(|gd| gd.offset_m).collect(),
        web_lines: Vec::new(),
        deck_width_m: g.deck_width_m,
        radius_m: g.radius_m,
        element_size_m: h,
        centroid_z_m: 0.0,
        node_station,
        girder_depths: girders.iter().map(|gd| gd.centroid_below_slab_m).collect(),
    };
    let warnings = quality(&deck);
    (deck, warnings)
}
