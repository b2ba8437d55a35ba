//! A synthetic room's semantic inputs: the class table, each instance's feature row and the
//! canonical negatives, and the files every layout writes them to.

use std::path::Path;

use super::files::png_u16;
use super::room::{NO_INSTANCE, Room, View};
use super::{ClassEmbeddings, SynthConfig};
use crate::io::npy::write_npy_f32;
use crate::io::write_atomic;
use crate::map::CANONICAL_NEGATIVES;
use crate::{Error, Result};

/// The encoder's name beside the semantic inputs.
const SEMANTIC_ENCODER: &str = "semantic/encoder.txt";
/// The canonical negatives' embeddings beside the semantic inputs.
const SEMANTIC_NEGATIVES: &str = "semantic/negatives.npy";

/// Class table and per-instance features of a room (every export and `write_scene`).
pub(crate) struct Semantics {
    pub(crate) instance_classes: Vec<String>,
    pub(crate) classes: Vec<String>,
    pub(crate) dim: usize,
    /// Row r = the embedding of instance r's class.
    pub(crate) table: Vec<f32>,
    /// The canonical negative phrases' embeddings (4×D) from the same table, when it has them.
    pub(crate) negatives: Option<Vec<f32>>,
    /// The encoder's name for `semantic/encoder.txt`.
    pub(crate) encoder: String,
}

impl Semantics {
    pub(crate) fn new(
        room: &Room,
        cfg: &SynthConfig,
        user: Option<&ClassEmbeddings>,
    ) -> Result<Semantics> {
        let instance_classes: Vec<String> = room.objects.iter().map(|o| o.class.clone()).collect();
        let mut classes = instance_classes.clone();
        classes.sort();
        classes.dedup();
        let generated;
        let (emb, encoder) = match user {
            Some(e) => {
                e.check_covers(&classes)?;
                let name = e.source.file_stem().map_or_else(
                    || "user-table".to_string(),
                    |s| s.to_string_lossy().into_owned(),
                );
                (e, name)
            }
            None => {
                let mut names = classes.clone();
                names.extend(CANONICAL_NEGATIVES.iter().map(|n| n.to_string()));
                generated = ClassEmbeddings::random(&names, cfg.feature_dim, cfg.seed);
                (&generated, format!("synthetic-random-{}", cfg.feature_dim))
            }
        };
        let negatives = CANONICAL_NEGATIVES
            .iter()
            .map(|n| emb.get(n).map(<[f32]>::to_vec))
            .collect::<Option<Vec<Vec<f32>>>>()
            .map(|rows| rows.concat());
        let mut table = Vec::with_capacity(instance_classes.len() * emb.dim);
        for c in &instance_classes {
            table.extend_from_slice(
                emb.get(c).ok_or_else(|| {
                    Error::invalid(&emb.source, format!("no embedding for '{c}'"))
                })?,
            );
        }
        Ok(Semantics {
            instance_classes,
            classes,
            dim: emb.dim,
            table,
            negatives,
            encoder,
        })
    }

    /// `semantic/encoder.txt` and, when the table has them, `semantic/negatives.npy` (the
    /// canonical negatives' embeddings, which a run carries into its map for `xgs query`).
    pub(crate) fn write_meta(&self, dir: &Path) -> Result<()> {
        write_atomic(
            &dir.join(SEMANTIC_ENCODER),
            format!("{}\n", self.encoder).as_bytes(),
        )?;
        if let Some(n) = &self.negatives {
            write_npy_f32(
                &dir.join(SEMANTIC_NEGATIVES),
                n,
                CANONICAL_NEGATIVES.len(),
                self.dim,
            )?;
        }
        Ok(())
    }

    pub(crate) fn write_frame(
        &self,
        dir: &Path,
        stem: &str,
        view: &View,
        cfg: &SynthConfig,
    ) -> Result<()> {
        let p = dir.join(format!("semantic/regions/{stem}.png"));
        write_atomic(
            &p,
            &png_u16(view.instance.clone(), cfg.width, cfg.height, &p)?,
        )?;
        write_npy_f32(
            &dir.join(format!("semantic/features/{stem}.npy")),
            &self.table,
            self.instance_classes.len(),
            self.dim,
        )
    }

    pub(crate) fn write_classes(&self, dir: &Path) -> Result<()> {
        let json = serde_json::json!({
            "instances": self.instance_classes,
            "classes": self.classes,
            "background": NO_INSTANCE,
            "feature_dim": self.dim,
        });
        let path = dir.join("semantic/classes.json");
        let text = serde_json::to_string_pretty(&json).map_err(|e| Error::serde(&path, e))?;
        write_atomic(&path, text.as_bytes())?;
        self.write_meta(dir)
    }
}
