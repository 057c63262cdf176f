//! Asset import: manifest, glTF/GLB and OBJ loading with validation.
