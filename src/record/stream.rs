//! An `.rrd` file written offscreen with rerun's own parts: the chunks of
//! `re_chunk` and the encoder of `re_log_encoding`, the same encoder (and
//! so the same file format) that `re_sdk`'s `RecordingStreamBuilder::save`
//! drives. Without `re_sdk` the build is about 90 crates lighter: its
//! gRPC client, its importers (MCAP, with the C builds of lz4 and zstd)
//! and the video decoders they turn on, none of which writing a file uses.
//!
//! A file holds two stores: the recording (every [`RrdFile::log_static`],
//! [`RrdFile::log_rows`] and [`RrdFile::send_columns`]) and, when
//! [`RrdFile::blueprint`] is called, one blueprint, made the active and
//! default layout of [`super::APPLICATION_ID`]. Every chunk is written as
//! it is logged, in order; [`RrdFile::finish`] writes the footer.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use re_chunk::{Chunk, ChunkId, RowId, TimeColumn};
use re_log_encoding::rrd::EncodingOptions;
use re_log_encoding::Encoder;
use re_log_types::{
    BlueprintActivationCommand, EntityPath, LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreKind,
    StoreSource, TimeCell, TimePoint,
};
use re_sdk_types::archetypes::RecordingInfo;
use re_sdk_types::components::Timestamp;
use re_sdk_types::{AsComponents, SerializedComponentColumn};

/// What writing a recording can fail with: the file, the encoder or a
/// chunk rerun refuses (columns of different lengths).
pub(super) type Res<T = ()> = Result<T, Box<dyn std::error::Error>>;

/// One `.rrd` file being written.
pub(super) struct RrdFile {
    encoder: Encoder<BufWriter<File>>,
    recording: StoreId,
}

/// A time cell of `secs` seconds on a duration timeline, rounded to the
/// nanosecond as [`TimeColumn::new_duration_secs`] rounds a column.
pub(super) fn duration_secs(secs: f64) -> TimeCell {
    TimeCell::from_duration_nanos((1e9 * secs).round() as i64)
}

/// The store's header message: its id and where it came from.
fn store_info(id: &StoreId) -> LogMsg {
    let source = StoreSource::Other(format!("exo-testbed {}", env!("CARGO_PKG_VERSION")));
    LogMsg::SetStoreInfo(SetStoreInfo {
        row_id: *RowId::new(),
        info: StoreInfo::new(id.clone(), source),
    })
}

impl RrdFile {
    /// Creates (or truncates) `path` and starts a recording of
    /// `application_id` named `name` (the viewer's title for it) that
    /// started now, compressed as `re_sdk`'s file sink compresses.
    pub(super) fn create(path: &Path, application_id: &'static str, name: &str) -> Res<Self> {
        let file = BufWriter::new(File::create(path)?);
        let encoder = Encoder::new_eager(
            re_build_info::CrateVersion::LOCAL,
            EncodingOptions::PROTOBUF_COMPRESSED,
            file,
        )?;
        let recording = StoreId::random(StoreKind::Recording, application_id);
        let mut out = Self { encoder, recording };
        out.encoder.append(&store_info(&out.recording))?;
        let info = RecordingInfo::new()
            .with_start_time(Timestamp::now())
            .with_name(name);
        out.chunk(
            out.recording.clone(),
            EntityPath::properties(),
            TimePoint::default(),
            &info,
        )?;
        Ok(out)
    }

    /// Writes `chunk` into the store `store`.
    fn send(&mut self, store: StoreId, chunk: &Chunk) -> Res {
        let msg = LogMsg::ArrowMsg(store, chunk.to_arrow_msg()?);
        self.encoder.append(&msg)?;
        Ok(())
    }

    /// One row of `value` at `entity` and `time` in `store`.
    fn chunk(
        &mut self,
        store: StoreId,
        entity: EntityPath,
        time: TimePoint,
        value: &dyn AsComponents,
    ) -> Res {
        let chunk = Chunk::builder(entity)
            .with_archetype(RowId::new(), time, value)
            .build()?;
        self.send(store, &chunk)
    }

    /// `value` at `entity` on no timeline: it holds for the whole
    /// recording and shadows temporal data of the same components.
    pub(super) fn log_static(
        &mut self,
        entity: impl Into<EntityPath>,
        value: &dyn AsComponents,
    ) -> Res {
        self.chunk(
            self.recording.clone(),
            entity.into(),
            TimePoint::default(),
            value,
        )
    }

    /// Rows at `entity`, each `value` at its `time`, as one chunk.
    pub(super) fn log_rows<'a>(
        &mut self,
        entity: impl Into<EntityPath>,
        rows: impl IntoIterator<Item = (TimePoint, &'a dyn AsComponents)>,
    ) -> Res {
        let mut chunk = Chunk::builder(entity.into());
        for (time, value) in rows {
            chunk = chunk.with_archetype(RowId::new(), time, value);
        }
        self.send(self.recording.clone(), &chunk.build()?)
    }

    /// Columns at `entity`: row i of each of `columns` at row i of each
    /// time column of `times`, as one chunk (`re_sdk`'s `send_columns`).
    pub(super) fn send_columns(
        &mut self,
        entity: impl Into<EntityPath>,
        times: impl IntoIterator<Item = TimeColumn>,
        columns: impl IntoIterator<Item = SerializedComponentColumn>,
    ) -> Res {
        let times = times
            .into_iter()
            .map(|column| (*column.timeline().name(), column))
            .collect();
        let components = columns
            .into_iter()
            .map(|column| (column.descriptor, column.list_array))
            .collect();
        let chunk = Chunk::from_auto_row_ids(ChunkId::new(), entity.into(), times, components)?;
        self.send(self.recording.clone(), &chunk)
    }

    /// A blueprint store for this recording's application: `write` logs
    /// its archetypes (each at its blueprint path, on the `blueprint`
    /// timeline at 0, as the viewer expects blueprint data), and the
    /// blueprint is then made the application's active and default one.
    pub(super) fn blueprint(&mut self, write: impl FnOnce(&mut Blueprint<'_>) -> Res) -> Res {
        let id = StoreId::random(
            StoreKind::Blueprint,
            self.recording.application_id().clone(),
        );
        self.encoder.append(&store_info(&id))?;
        write(&mut Blueprint {
            file: self,
            id: &id,
        })?;
        self.encoder.append(&LogMsg::BlueprintActivationCommand(
            BlueprintActivationCommand {
                blueprint_id: id.clone(),
                make_active: true,
                make_default: true,
            },
        ))?;
        Ok(())
    }

    /// Writes the footer (the file's chunk manifest), flushes and closes
    /// the file (no fsync: `--record /dev/null` or a pipe stays a valid
    /// target, as with the SDK's file sink).
    pub(super) fn finish(mut self) -> Res {
        self.encoder.finish()?;
        let mut file = self.encoder.into_inner()?;
        std::io::Write::flush(&mut file)?;
        Ok(())
    }
}

/// A blueprint being written into an [`RrdFile`] ([`RrdFile::blueprint`]).
pub(super) struct Blueprint<'a> {
    file: &'a mut RrdFile,
    id: &'a StoreId,
}

impl Blueprint<'_> {
    /// `value` at the blueprint path `entity` (`viewport`,
    /// `container/<uuid>`, `view/<uuid>/<property>`, ...).
    pub(super) fn log(&mut self, entity: impl Into<EntityPath>, value: &dyn AsComponents) -> Res {
        let time = TimePoint::from([("blueprint", TimeCell::from_sequence(0))]);
        self.file.chunk(self.id.clone(), entity.into(), time, value)
    }
}
