# recorder: rosbag2 (Jazzy) MCAP bags. Every key below is also a `recorder record` flag of
# the same name (dashes for underscores); the defaults here are the built-in defaults, so
# the node runs without this file.
# Read at start only: every key is read-only while recording (a ros2 param set is refused).
recorder:
  ros__parameters:
    # Chunk compression inside the .mcap files: zstd, lz4 or none. zstd writes the smallest
    # bags; lz4 costs the least CPU. An unknown name stops the recorder at start.
    compression: zstd
    # Uncompressed chunk size target [bytes]. Larger chunks compress better; everything in
    # the open chunk is lost if the recorder is killed with -9 before it is flushed.
    chunk_size: 1048576
    # Start a new file DIR_N.mcap when the current one reaches this size [bytes]; 0 = never.
    max_bag_size: 0
    # Start a new file after this much recorded time [s]; 0 = never.
    max_bag_duration: 0.0
    # Close the open chunk and push it to disk this often [s]: the most a kill -9 can lose.
    # Too small makes many tiny chunks (worse compression, larger index).
    flush_period: 1.0
    # How often the graph is searched for new topics [s] (-a records topics that appear
    # later). Too large misses the first messages of a new topic.
    discovery_period: 0.1
    # Samples per topic DDS holds for the recorder before dropping the oldest, at most: how
    # far it may fall behind a burst without loss.
    cache_samples: 20000
    # Bytes per topic DDS holds for the recorder (rustdds keeps taken samples too, up to the
    # limit, so this is the recorder's memory per topic): the sample limit is this over the
    # largest of the topic's first 32 samples (1000 until then), at most cache_samples.
    # 4 MiB: ~6000 samples of /odom (700 bytes), 60 s at 100 Hz.
    max_cache_size: 4194304
