"""Small public helpers the other layers share: safe output directories, JSON, figures."""
