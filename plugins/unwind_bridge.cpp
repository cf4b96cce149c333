/* The plugin's landing pads resume an exception with the unwinder that raised it.
 *
 * Every C++ exception is raised by libstdc++'s __cxa_throw, through the _Unwind_RaiseException
 * its (BIND_NOW) relocations were bound to when libstdc++ was loaded: libgcc_s's, or
 * libunwind.so.8's when that was already in the global scope (it is a dependency of
 * libgstreamer: gst-launch-1.0, and Python once gi has loaded GStreamer). A landing pad's
 * _Unwind_Resume must be the same unwinder's: one that cannot read the other's state aborts.
 * The plugin is loaded later than libstdc++ when an application loaded OpenCV first
 * (Python's `import cv2`), so the dynamic linker's choice for the plugin's own _Unwind_Resume
 * (the global scope first) can differ from libstdc++'s; linking libgcc statically fixes
 * only that order and breaks the others. So the plugin links with
 * -Wl,--wrap=_Unwind_Resume and resumes through the _Unwind_Resume of the very object that
 * libstdc++'s _Unwind_RaiseException slot points into (tests/python/test_unwind.py: every
 * import order and gst-launch-1.0).
 */
#include <dlfcn.h>
#include <elf.h>
#include <link.h>
#include <unwind.h>

#include <cstring>

extern "C" void __real__Unwind_Resume(struct _Unwind_Exception *exception);
extern "C" void __wrap__Unwind_Resume(struct _Unwind_Exception *exception);

namespace {

using ResumeFn = void (*)(struct _Unwind_Exception *);
ResumeFn g_resume = nullptr;

struct Search {
  void *raise = nullptr;  /* what libstdc++'s _Unwind_RaiseException slot holds */
};

/* A dynamic-section address: ld.so relocates them in place unless the section is read-only. */
template <typename T>
const T *dyn_ptr(const dl_phdr_info *info, ElfW(Addr) p) {
  return reinterpret_cast<const T *>(p < info->dlpi_addr ? info->dlpi_addr + p : p);
}

int find_raise(struct dl_phdr_info *info, size_t, void *data) {
  if (!info->dlpi_name || !std::strstr(info->dlpi_name, "libstdc++.so")) return 0;
  const ElfW(Dyn) *dyn = nullptr;
  for (int i = 0; i < info->dlpi_phnum; ++i)
    if (info->dlpi_phdr[i].p_type == PT_DYNAMIC)
      dyn = reinterpret_cast<const ElfW(Dyn) *>(info->dlpi_addr + info->dlpi_phdr[i].p_vaddr);
  if (!dyn) return 0;
  ElfW(Addr) symtab = 0, strtab = 0, jmprel = 0, rela = 0;
  size_t jmprel_size = 0, rela_size = 0;
  for (const ElfW(Dyn) *d = dyn; d->d_tag != DT_NULL; ++d) {
    switch (d->d_tag) {
      case DT_SYMTAB: symtab = d->d_un.d_ptr; break;
      case DT_STRTAB: strtab = d->d_un.d_ptr; break;
      case DT_JMPREL: jmprel = d->d_un.d_ptr; break;
      case DT_PLTRELSZ: jmprel_size = d->d_un.d_val; break;
      case DT_RELA: rela = d->d_un.d_ptr; break;
      case DT_RELASZ: rela_size = d->d_un.d_val; break;
      default: break;
    }
  }
  if (!symtab || !strtab) return 0;
  const ElfW(Sym) *syms = dyn_ptr<ElfW(Sym)>(info, symtab);
  const char *names = dyn_ptr<char>(info, strtab);
  const struct { ElfW(Addr) at; size_t size; } tables[] = {{jmprel, jmprel_size}, {rela, rela_size}};
  for (const auto &t : tables) {
    if (!t.at) continue;
    const ElfW(Rela) *r = dyn_ptr<ElfW(Rela)>(info, t.at);
    for (size_t i = 0; i < t.size / sizeof(ElfW(Rela)); ++i) {
      const unsigned type = ELF64_R_TYPE(r[i].r_info);
      if (type != R_X86_64_JUMP_SLOT && type != R_X86_64_GLOB_DAT) continue;
      if (std::strcmp(names + syms[ELF64_R_SYM(r[i].r_info)].st_name, "_Unwind_RaiseException") != 0) continue;
      static_cast<Search *>(data)->raise = *reinterpret_cast<void **>(info->dlpi_addr + r[i].r_offset);
      return 1;
    }
  }
  return 0;
}

/* libstdc++'s unwinder's _Unwind_Resume; the dynamic linker's choice when it cannot be told. */
ResumeFn resolve() {
  Search s;
  dl_iterate_phdr(find_raise, &s);
  Dl_info where;
  if (s.raise && dladdr(s.raise, &where) && where.dli_fname) {
    if (void *h = dlopen(where.dli_fname, RTLD_NOW | RTLD_NOLOAD)) {
      void *resume = dlsym(h, "_Unwind_Resume");
      Dl_info in;
      const bool same = resume && dladdr(resume, &in) && in.dli_fbase == where.dli_fbase;
      dlclose(h);
      if (same) return reinterpret_cast<ResumeFn>(resume);
    }
  }
  return &__real__Unwind_Resume;
}

/* At load (libstdc++, a dependency, is relocated by then), not during an unwind. */
__attribute__((constructor)) void resolve_at_load() { __atomic_store_n(&g_resume, resolve(), __ATOMIC_RELEASE); }

}  // namespace

extern "C" __attribute__((visibility("hidden"))) void __wrap__Unwind_Resume(struct _Unwind_Exception *exception) {
  ResumeFn f = __atomic_load_n(&g_resume, __ATOMIC_ACQUIRE);
  if (!f) f = resolve();
  f(exception);
  __builtin_unreachable();
}
