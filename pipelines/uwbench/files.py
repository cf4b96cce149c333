"""Writing the files the scorer makes (reports, CSVs, run results) by the project's rule:
atomic replace (temporary file in the same folder, then rename) only for regular files and
new paths; a symlink is followed and its target written the same way; a character device
(/dev/null) is written through; anything else (FIFO, socket, folder, block device) is refused."""
import os
import stat


class WriteError(OSError):
    pass


def write_bytes(path, data, fsync=False):
    target = os.path.realpath(path)  # follows every symlink, also dangling ones' names
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        if stat.S_ISCHR(st.st_mode):
            with open(target, "wb") as f:
                f.write(data)
            return
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise WriteError(f"refusing to write '{path}': {kind}")
    tmp = f"{target}.tmp.{os.getpid()}"
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        if st is not None:
            os.chmod(tmp, stat.S_IMODE(st.st_mode))
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_text(path, text, fsync=False):
    write_bytes(path, text.encode("utf-8"), fsync=fsync)
