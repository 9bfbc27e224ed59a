//! raig-io: recordings in and out of files. CSV with a header row, columns chosen by name or
//! glob, a unit scale into deg/s, optional truth columns, and errors that name the file, line
//! and column. Writers emit plain CSV that pandas and numpy read as is.

pub mod csv_io;

pub use csv_io::{
    ColumnSelection, CsvError, ReadReport, TimeGap, read_csv, read_csv_from, write_columns_csv,
    write_csv, write_csv_to,
};
