//! raig-io: recordings in and out of files. CSV with a header row, columns chosen by name or
//! glob, a unit scale into deg/s, optional truth columns, plain or gzip-compressed (`input`),
//! and errors that name the file, line and column. Writers emit plain CSV that pandas and numpy read as is, atomically (`atomic`).
//! `array` reads arrays of mounted IMUs into body axes (and their accelerometers into the body
//! frame) and `csv_stream` reads frame by frame; `bag` reads an array's IMU topics from a ROS 2
//! bag (MCAP) and writes `sensor_msgs/msg/Imu` messages.
//! The simulator, which writes recordings of the same shape, is the `raig-sim` crate.

pub mod array;
pub mod atomic;
pub mod bag;
pub mod checks;
pub mod csv_error;
pub mod csv_io;
mod csv_plan;
mod csv_records;
mod csv_rows;
pub mod csv_stream;
pub mod csv_write;
pub mod input;
pub mod table;
pub mod writer;

pub use array::{ArrayDescription, ArrayError, ArrayFile, STANDARD_GRAVITY_MPS2, SpecificForce};
pub use atomic::{AtomicFile, refuse_same_file, write_atomic};
pub use checks::{Implausible, TimeGap};
pub use csv_io::{ColumnSelection, CsvError, ReadReport, read_csv, read_csv_from, read_csv_scaled};
pub use csv_stream::{CsvFrames, Prefetched, StreamFrame};
pub use csv_write::{
    ColumnsWriter, csv_records_bytes, read_table_csv, table_csv_bytes, write_columns_csv,
    write_csv, write_csv_to, write_table_csv,
};
pub use input::{Input, open_input};
pub use table::{NumericTable, pattern_matches, read_numeric_columns};
pub use writer::{NpySidecar, RecordingWriter, read_npy, write_recording};

/// Read a recording from `.csv` or `.npy` (by extension).
pub fn read_recording(
    path: &std::path::Path,
    columns: &ColumnSelection,
) -> Result<(raig_core::Recording, ReadReport), CsvError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
    {
        read_npy(path, columns)
    } else {
        read_csv(path, columns)
    }
}
