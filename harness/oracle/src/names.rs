//! Interned names: the oracle keeps a record per vehicle-step, so ids are stored as
//! small integers rather than cloned strings.

use std::collections::HashMap;

/// A vehicle or lane name, interned.
pub(crate) type Name = u32;

#[derive(Debug, Default)]
pub(crate) struct Names {
    names: Vec<String>,
    ids: HashMap<String, Name>,
}

impl Names {
    pub(crate) fn intern(&mut self, name: &str) -> Name {
        if let Some(&id) = self.ids.get(name) {
            return id;
        }
        let id = Name::try_from(self.names.len()).unwrap_or(Name::MAX);
        self.names.push(name.to_owned());
        self.ids.insert(name.to_owned(), id);
        id
    }

    pub(crate) fn get(&self, name: &str) -> Option<Name> {
        self.ids.get(name).copied()
    }

    pub(crate) fn name(&self, id: Name) -> &str {
        self.names.get(id as usize).map_or("?", String::as_str)
    }
}
