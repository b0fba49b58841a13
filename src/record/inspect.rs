//! `testbed inspect`: reads a `.rrd` back with rerun's own decoder
//! (`re_log_encoding`) and summarises it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use re_chunk::external::arrow::array::Array as _;
use re_chunk::Chunk;
use re_log_encoding::{Decodable as _, DecoderApp, StreamFooter};
use re_log_types::LogMsg;
use re_sdk_types::archetypes::TextDocument;
use serde::Serialize;

use super::{RecordError, INFO_SUMMARY, TIMELINE};

/// One entity of the recording.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EntitySummary {
    /// Entity path, without the leading `/`.
    pub path: String,
    /// Static data only (no time).
    #[serde(rename = "static")]
    pub is_static: bool,
    /// Component name (`Archetype:field`) → number of rows holding it.
    pub components: BTreeMap<String, usize>,
}

/// The time range of one timeline, s.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TimeRange {
    /// First time, s.
    pub min: f64,
    /// Last time, s.
    pub max: f64,
}

/// What `testbed inspect` reports.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Inspection {
    /// The file.
    pub path: String,
    /// File size, bytes.
    pub bytes: u64,
    /// Application id of the recording.
    pub application_id: String,
    /// Recording id.
    pub recording_id: String,
    /// Whether a blueprint (viewer layout) is stored beside the data.
    pub has_blueprint: bool,
    /// Every entity, sorted by path.
    pub entities: Vec<EntitySummary>,
    /// Time range per timeline, s (the `sim_time` timeline, and any other).
    pub time_range: BTreeMap<String, TimeRange>,
    /// The stored run summary (`info/summary`, the `summary.json` schema).
    pub summary: Option<serde_json::Value>,
}

impl Inspection {
    /// Human-readable report.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{} ({} bytes)", self.path, self.bytes);
        let _ = writeln!(s, "application id: {}", self.application_id);
        let _ = writeln!(s, "recording id:   {}", self.recording_id);
        let _ = writeln!(
            s,
            "blueprint:      {}",
            if self.has_blueprint { "yes" } else { "no" }
        );
        for (name, r) in &self.time_range {
            let _ = writeln!(s, "time range:     {name} {:.3} s to {:.3} s", r.min, r.max);
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "{:<40} {:<8} components (rows)", "entity", "kind");
        for e in &self.entities {
            let comps: Vec<String> = e
                .components
                .iter()
                .map(|(c, n)| format!("{c} ({n})"))
                .collect();
            let kind = if e.is_static { "static" } else { "temporal" };
            let _ = writeln!(s, "{:<40} {:<8} {}", e.path, kind, comps.join(", "));
        }
        if let Some(summary) = &self.summary {
            let _ = writeln!(s);
            let _ = writeln!(s, "stored run summary ({INFO_SUMMARY}):");
            let _ = writeln!(
                s,
                "{}",
                serde_json::to_string_pretty(summary).unwrap_or_default()
            );
        }
        s
    }
}

/// Whether `data` ends with a stream footer whose footer payload is in the
/// file and passes its CRC (what rerun's `read_rrd_footer` checks). The
/// decoder itself stops quietly at a partial last frame.
fn ends_with_stream_footer(data: &[u8]) -> bool {
    let n = StreamFooter::ENCODED_SIZE_BYTES;
    if data.len() < n {
        return false;
    }
    let Ok(footer) = StreamFooter::from_rrd_bytes(&data[data.len() - n..]) else {
        return false;
    };
    !footer.entries.is_empty()
        && footer.entries.iter().all(|e| {
            let span = &e.rrd_footer_byte_span_from_start_excluding_header;
            let (start, end) = (span.start as usize, (span.start + span.len) as usize);
            end <= data.len() - n
                && StreamFooter::compute_crc(&data[start..end]) == e.crc_excluding_header
        })
}

/// Decodes `path` and summarises its recording. A file that is not an
/// rrd, is truncated (no end-of-stream footer) or holds no recording is an
/// error.
pub fn inspect(path: &Path) -> Result<Inspection, RecordError> {
    let (name, data) = read(path)?;
    let decode_err = |message: String| RecordError::Decode {
        path: name.clone(),
        message,
    };
    if data.is_empty() {
        return Err(decode_err(
            "the file is empty (0 bytes): its writer never wrote to it".into(),
        ));
    }
    let bytes = data.len() as u64;
    let mut messages = DecoderApp::decode_lazy(data.as_slice());
    let mut store = None;
    let mut has_blueprint = false;
    let mut entities: BTreeMap<String, EntitySummary> = BTreeMap::new();
    let mut ranges: BTreeMap<String, TimeRange> = BTreeMap::new();
    let mut summary_text = None;
    let summary_component = TextDocument::descriptor_text().component;
    for msg in messages.by_ref() {
        let msg = msg.map_err(|e| decode_err(e.to_string()))?;
        let (store_id, arrow) = match &msg {
            LogMsg::SetStoreInfo(info) => {
                let id = &info.info.store_id;
                if id.is_recording() {
                    store.get_or_insert_with(|| id.clone());
                } else {
                    has_blueprint = true;
                }
                continue;
            }
            LogMsg::ArrowMsg(id, arrow) => (id, arrow),
            LogMsg::BlueprintActivationCommand(_) => continue,
        };
        if !store_id.is_recording() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| decode_err(e.to_string()))?;
        let path = chunk.entity_path().to_string();
        let path = path.trim_start_matches('/').to_string();
        if path == INFO_SUMMARY {
            for texts in chunk.iter_component::<re_sdk_types::components::Text>(summary_component) {
                if let Some(t) = texts.first() {
                    summary_text = Some(t.as_str().to_string());
                }
            }
        }
        let e = entities
            .entry(path.clone())
            .or_insert_with(|| EntitySummary {
                path,
                is_static: true,
                components: BTreeMap::new(),
            });
        e.is_static &= chunk.is_static();
        for col in chunk.components().values() {
            let rows = col.list_array.len() - col.list_array.null_count();
            *e.components
                .entry(col.descriptor.component.to_string())
                .or_default() += rows;
        }
        for (timeline, column) in chunk.timelines() {
            let r = column.time_range();
            let scale = if timeline.as_str() == TIMELINE
                || column.timeline().typ() == re_log_types::TimeType::DurationNs
            {
                1e-9
            } else {
                1.0
            };
            let (lo, hi) = (
                r.min().as_i64() as f64 * scale,
                r.max().as_i64() as f64 * scale,
            );
            let entry = ranges
                .entry(timeline.as_str().to_string())
                .or_insert(TimeRange { min: lo, max: hi });
            entry.min = entry.min.min(lo);
            entry.max = entry.max.max(hi);
        }
    }
    let manifests = messages
        .rrd_manifests()
        .map_err(|e| decode_err(e.to_string()))?;
    if manifests.is_empty() || !ends_with_stream_footer(&data) {
        return Err(decode_err(
            "the stream ends without its end-of-stream footer: the file is truncated, or its writer did not finish"
                .into(),
        ));
    }
    let Some(store) = store else {
        return Err(decode_err("it holds no recording".into()));
    };
    let summary = match summary_text {
        Some(t) => Some(
            serde_json::from_str(&t)
                .map_err(|e| decode_err(format!("{INFO_SUMMARY} is not JSON: {e}")))?,
        ),
        None => None,
    };
    Ok(Inspection {
        path: name,
        bytes,
        application_id: store.application_id().to_string(),
        recording_id: store.recording_id().to_string(),
        has_blueprint,
        entities: entities.into_values().collect(),
        time_range: ranges,
        summary,
    })
}

/// The file's name, as errors give it, and its bytes.
fn read(path: &Path) -> Result<(String, Vec<u8>), RecordError> {
    let name = path.display().to_string();
    let data = std::fs::read(path).map_err(|error| RecordError::Read {
        path: name.clone(),
        error,
    })?;
    Ok((name, data))
}

/// One row of an entity's `Transform3D` as stored: its time on the
/// `sim_time` timeline (`None`: static) and the translation and rotation
/// the row carries, if any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransformRow {
    /// `sim_time`, s; `None` for a static row.
    pub t: Option<f64>,
    /// Translation, m.
    pub translation: Option<[f32; 3]>,
    /// Rotation, quaternion `[x, y, z, w]`.
    pub quaternion: Option<[f32; 4]>,
}

/// Every `Transform3D` row of the recording at `path`, by entity path
/// (without the leading `/`), decoded with rerun's own decoder.
pub fn transform_rows(path: &Path) -> Result<BTreeMap<String, Vec<TransformRow>>, RecordError> {
    use re_sdk_types::archetypes::Transform3D;
    use re_sdk_types::components::{RotationQuat, Translation3D};
    let (name, data) = read(path)?;
    let decode_err = |message: String| RecordError::Decode {
        path: name.clone(),
        message,
    };
    let translation = Transform3D::descriptor_translation().component;
    let quaternion = Transform3D::descriptor_quaternion().component;
    let timeline = re_log_types::TimelineName::from_static_str(TIMELINE);
    let mut out: BTreeMap<String, Vec<TransformRow>> = BTreeMap::new();
    for msg in DecoderApp::decode_lazy(data.as_slice()) {
        let msg = msg.map_err(|e| decode_err(e.to_string()))?;
        let LogMsg::ArrowMsg(id, arrow) = &msg else {
            continue;
        };
        if !id.is_recording() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| decode_err(e.to_string()))?;
        let has = |c| {
            chunk
                .components()
                .values()
                .any(|col| col.descriptor.component == c)
        };
        if !has(translation) && !has(quaternion) {
            continue;
        }
        let times: Vec<Option<f64>> = chunk
            .iter_indices(&timeline)
            .map(|(t, _)| (!t.is_static()).then(|| t.as_i64() as f64 * 1e-9))
            .collect();
        let ts: Vec<Option<[f32; 3]>> = chunk
            .iter_component::<Translation3D>(translation)
            .map(|v| v.first().map(|t| [t.0 .0[0], t.0 .0[1], t.0 .0[2]]))
            .collect();
        let qs: Vec<Option<[f32; 4]>> = chunk
            .iter_component::<RotationQuat>(quaternion)
            .map(|v| v.first().map(|q| q.0 .0))
            .collect();
        let rows = out
            .entry(
                chunk
                    .entity_path()
                    .to_string()
                    .trim_start_matches('/')
                    .to_string(),
            )
            .or_default();
        for (i, t) in times.into_iter().enumerate() {
            rows.push(TransformRow {
                t,
                translation: ts.get(i).copied().flatten(),
                quaternion: qs.get(i).copied().flatten(),
            });
        }
    }
    Ok(out)
}

/// One view of a recording's stored layout, as the blueprint holds it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlueprintView {
    /// Its display name.
    pub name: String,
    /// Its class (`3D`, `TimeSeries`, `TextDocument`).
    pub class: String,
    /// The property archetypes stored under it (`EyeControls3D`,
    /// `ScalarAxis`, `PlotLegend`, ...).
    pub properties: Vec<String>,
    /// `EyeControls3D:position`, m.
    pub eye_position: Option<[f32; 3]>,
    /// `ScalarAxis:range`.
    pub range: Option<[f64; 2]>,
}

/// The views of the layout stored in the recording at `path`.
pub fn blueprint_views(path: &Path) -> Result<Vec<BlueprintView>, RecordError> {
    use re_sdk_types::blueprint::archetypes::{EyeControls3D, ScalarAxis, ViewBlueprint};
    use re_sdk_types::blueprint::components::ViewClass;
    use re_sdk_types::components::{Name, Position3D, Range1D};
    let (name, data) = read(path)?;
    let decode_err = |message: String| RecordError::Decode {
        path: name.clone(),
        message,
    };
    let mut views: BTreeMap<String, BlueprintView> = BTreeMap::new();
    for msg in DecoderApp::decode_lazy(data.as_slice()) {
        let msg = msg.map_err(|e| decode_err(e.to_string()))?;
        let LogMsg::ArrowMsg(id, arrow) = &msg else {
            continue;
        };
        if id.is_recording() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| decode_err(e.to_string()))?;
        let path = chunk.entity_path().to_string();
        let parts: Vec<&str> = path.trim_start_matches('/').split('/').collect();
        let (["view", id] | ["view", id, _]) = parts.as_slice() else {
            continue;
        };
        let view = views.entry(id.to_string()).or_default();
        if let ["view", _, property] = parts.as_slice() {
            view.properties.push(property.to_string());
        }
        let first = |mut it: Box<dyn Iterator<Item = Option<String>> + '_>| it.find_map(|x| x);
        let name = chunk
            .iter_component::<Name>(ViewBlueprint::descriptor_display_name().component)
            .map(|v| v.first().map(|n| n.0 .0.to_string()));
        if let Some(n) = first(Box::new(name)) {
            view.name = n;
        }
        let class = chunk
            .iter_component::<ViewClass>(ViewBlueprint::descriptor_class_identifier().component)
            .map(|v| v.first().map(|c| c.0 .0.to_string()));
        if let Some(c) = first(Box::new(class)) {
            view.class = c;
        }
        for p in chunk.iter_component::<Position3D>(EyeControls3D::descriptor_position().component)
        {
            if let Some(p) = p.first() {
                view.eye_position = Some(p.0 .0);
            }
        }
        for r in chunk.iter_component::<Range1D>(ScalarAxis::descriptor_range().component) {
            if let Some(r) = r.first() {
                view.range = Some(r.0 .0);
            }
        }
    }
    Ok(views.into_values().collect())
}
