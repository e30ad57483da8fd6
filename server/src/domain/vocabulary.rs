//! A protocol's language vocabulary: the objects with their aliases, the attribute words, the
//! verbs with synonyms. The `instruction_vocabulary` gate checks instructions against it.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// An object of the vocabulary and the attributes that tell it apart.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct VocabObject {
    /// Its name ("cup").
    pub name: String,
    /// Known aliases that must not be used for it ("mug").
    #[serde(default)]
    pub aliases: Vec<String>,
}

/// The language vocabulary instructions are checked against. Empty: only the length rule.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Vocabulary {
    #[serde(default)]
    pub objects: Vec<VocabObject>,
    /// Colour words.
    #[serde(default)]
    pub colours: Vec<String>,
    /// Material words.
    #[serde(default)]
    pub materials: Vec<String>,
    /// Shape and size words.
    #[serde(default)]
    pub shapes: Vec<String>,
    /// Spatial terms ("left", "on", "upright").
    #[serde(default)]
    pub spatial: Vec<String>,
    /// Verbs and their synonyms (`"pick": ["grasp", "grab", "take"]`).
    #[serde(default)]
    pub verbs: BTreeMap<String, Vec<String>>,
    /// Other allowed words (articles, prepositions, particles).
    #[serde(default)]
    pub other: Vec<String>,
}

impl Vocabulary {
    /// Whether the vocabulary is empty (the vocabulary gate then checks only length).
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty() && self.colours.is_empty() && self.verbs.is_empty()
    }

    /// Every allowed word, lowercase.
    pub fn words(&self) -> Vec<String> {
        let mut w: Vec<String> = Vec::new();
        for o in &self.objects {
            w.extend(o.name.split_whitespace().map(str::to_lowercase));
        }
        for list in [&self.colours, &self.materials, &self.shapes, &self.spatial, &self.other] {
            w.extend(list.iter().flat_map(|x| x.split_whitespace().map(str::to_lowercase)));
        }
        for (verb, syn) in &self.verbs {
            w.extend(verb.split_whitespace().map(str::to_lowercase));
            w.extend(syn.iter().flat_map(|x| x.split_whitespace().map(str::to_lowercase)));
        }
        w.sort();
        w.dedup();
        w
    }

    /// Attribute words (colours, materials, shapes and sizes).
    pub fn attributes(&self) -> Vec<String> {
        self.colours.iter().chain(&self.materials).chain(&self.shapes).map(|x| x.to_lowercase()).collect()
    }
}
