"""The job stage: plan a render, run it through one loop on a backend, report what it did.

- :mod:`.plan`: everything checked and loaded; frame hashes; which frames are done;
- :mod:`.loop`: the one run loop (resume, writer, video, report) over any backend;
- :mod:`.local` and :mod:`.dask`: the backends (this process; a Dask cluster);
- :mod:`.writer`: the writer thread; :mod:`.report`: the frozen RunReport (report.json).
"""
